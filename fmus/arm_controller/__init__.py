"""The centralised sliding-mode controller of the two-link arm: ``centralised`` (the law, pure math; its C twin
in c/), ``closed_loop`` (the sampled loop linearised at a pose, design time) and
``interface`` (the FMU's declaration). Nothing is imported here on purpose (the package is copied into
an FMU under another name)."""
