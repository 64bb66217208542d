"""Working with the tools FMI and SSP users already have: a scenario exported as an SSP archive
(:mod:`.ssp_export`) and an exported archive run in fmpy's SSP simulator (:mod:`.fmpy_ssp`)."""
