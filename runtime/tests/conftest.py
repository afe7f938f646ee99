"""runtime/tests: torch-free checks of c2ftp_runtime (a runtime-only install runs them)."""
