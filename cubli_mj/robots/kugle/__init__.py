"""The Kugle ballbot of Jespersen's MSc thesis (Aalborg University, 2019): a body balancing on a ball through three
omniwheels. So far: the parameter schema and the constants of the thesis's model, including the omniwheel
kinematics matrix and the wheels' armature on the body-ball joint (plant.py, parameters in models/kugle.toml)."""
