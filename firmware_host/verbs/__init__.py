"""One module per ``gaitd`` verb; see ``firmware_host.cli``."""
