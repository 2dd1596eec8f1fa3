"""The Kugle ballbot of Jespersen's MSc thesis (Aalborg University, 2019): a body balancing on a ball through three
omniwheels. The parameter schema and the constants of the thesis's model (plant.py, models/kugle.toml), its
state conventions, the three MuJoCo variants (builder.py: thesis, exact.py: exact, rollers.py: rollers), the Ch. 5 analytic model,
the estimators in the loop, cross-checks and the thesis's experiments."""
