"""Layer 2, ``fuzzy``: the Mamdani engine (``engine``), the FEPF's genome and the paper's
designs (``genome``) and the parameter files that carry them (``params``).

May import: ``util``, ``world``.
"""
