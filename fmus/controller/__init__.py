"""Controller math for the sliding-mode / shaped-input controller (paper section 3.1, eqs. 13-23).

``design``: design-time math (surfaces, equivalent and discrete gains, reports; scipy imported lazily).
``laws``: runtime laws evaluated every sample (numpy only). Both use relative imports only, since they are
copied into an FMU's resources under another package name. Nothing is imported here on purpose.
"""
