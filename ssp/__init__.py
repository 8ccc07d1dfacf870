"""The project's SSP sources: the SSDs, their .ssv parameter sets and generate.py, which writes them
(a clone's ssp/; an installed wheel's orchestrator/ssp/, see orchestrator/paths.py)."""
