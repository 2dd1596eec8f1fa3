"""Bobrow's Cubli (USP 2022): its parameter schema and constants, MJCF and URDF builders, the exact and the
thesis's analytic models and the ETH momentum model, state conventions, cross-checks and the seeds'
experiments."""
