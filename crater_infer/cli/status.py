"""The exit statuses of ``crater-infer``, named in one place."""

OK = 0
BAD_INPUT = 2  # one line naming the file, row, column or option; nothing written
FAILED_CHECKS = 3  # a fit (or calibration) that ran but failed its checks; still saved
INTERRUPTED = 130  # Ctrl-C (SIGINT): what finished is kept and said
TERMINATED = 143  # SIGTERM (a scheduler, timeout, kill), handled as Ctrl-C is
