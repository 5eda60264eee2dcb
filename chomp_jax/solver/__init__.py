from chomp_jax.solver.solve import fine_check, jit_solve, make_seeds, solve, validate_inputs
