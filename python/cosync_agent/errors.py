"""Why a participant stops, and with which exit code (as `cosync::sdk::SdkError`)."""


class AgentError(Exception):
    """The run failed after the handshake started (exit code 1; the barrier is marked failed
    so that the coordinator reacts at once)."""

    exit_code = 1


class ConfigError(AgentError):
    """The configuration does not fit this agent: wrong participant kind, bad `params`, wrong
    `x0` length, a feedthrough declaration the model contradicts (exit code 2, before the
    handshake)."""

    exit_code = 2
