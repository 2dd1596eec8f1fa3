"""Package data, installed as ``cubli_mj.models``: one parameter file per robot (``<robot>.toml``) and the models
the builders generate from them (``generated/``). Read them with :func:`cubli_mj.resources.model_file`."""
