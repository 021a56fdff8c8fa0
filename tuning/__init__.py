"""GA tuning of the FEPF genome (Sec. 3.3, Table IV): ``python -m tuning.ga``."""
