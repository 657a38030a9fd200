"""Perfect-tracking bounds: the TOPP-RA bound and the open-loop check of a path.

May import: core, spec, model, reference, control, sim, evaluation."""
