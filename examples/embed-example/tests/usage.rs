//! `embed-example` without its arguments says how to call it and exits 2 (bad usage, as
//! every cosync command does); tests/embed.rs at the repository root runs it.

#[test]
fn without_arguments_it_prints_its_usage_and_exits_2() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_embed-example"))
        .output()
        .expect("run embed-example");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("usage: embed-example TOPOLOGY OUT_DIR"),
        "{err}"
    );
}
