"""The centralised sliding-mode controller of the two-link arm: ``centralised`` (the law, pure math) and
``interface`` (the FMU's declaration). Nothing is imported here on purpose (the package is copied into
an FMU under another name)."""
