"""Evaluation of chromosomes: the organiser in the loop of the simulator (paper Sect. V)."""
