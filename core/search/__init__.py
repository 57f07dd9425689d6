"""The searches that evolve a spec's organisers behind one ask/tell protocol: the paper's GA
and CMA-ES (docs/MODEL.md, "Second search: CMA-ES")."""
