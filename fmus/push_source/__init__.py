"""A pulse of force for the plant's push inputs (a source FMU: no inputs)."""
