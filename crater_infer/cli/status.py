"""The exit statuses of ``crater-infer``, named in one place."""

OK = 0
BAD_INPUT = 2
FAILED_CHECKS = 3
INTERRUPTED = 130
TERMINATED = 143

MEANINGS = {
    OK: "success",
    BAD_INPUT: "bad input: one line naming the file, row, column or option; nothing written",
    FAILED_CHECKS: "a fit (or calibration) that ran but failed its checks; still saved",
    INTERRUPTED: "Ctrl-C (SIGINT): what finished is kept and said",
    TERMINATED: "SIGTERM (a scheduler, timeout, kill), handled as Ctrl-C is",
}
