//! How a command ends, as a number: every command's error type says its own exit code
//! through [`ExitStatus`], so the program that maps errors to exit codes needs to know no
//! error type but its own (docs/failures.md lists the codes).

/// Exit code: the run failed, results so far are kept; or a command's answer is "no"
/// (`check`, `check-agent`).
pub const EXIT_FAILED: u8 = 1;
/// Exit code: bad input, nothing was run.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code: interrupted by Ctrl-C, SIGTERM or SIGHUP.
pub const EXIT_INTERRUPTED: u8 = 130;

/// An error that knows the exit code of the command it ends.
pub trait ExitStatus {
    /// [`EXIT_BAD_INPUT`], [`EXIT_FAILED`], [`EXIT_INTERRUPTED`], or another documented code.
    fn exit_code(&self) -> u8;
}
