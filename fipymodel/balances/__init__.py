"""Balance laws: each module declares its unknowns, parameters, terms, residual and Jacobian blocks."""
