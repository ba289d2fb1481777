"""Dynamics under the SC parameterization: passive joints, equation of motion, torques."""
