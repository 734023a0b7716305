"""From finished runs to findings: the statistics and tables of the report, the paper's claims
checked, the report's figures, Pareto fronts and the offline upper bound."""
