"""Certification of a controller over a population of patients (``cosim certify``): see
:mod:`cosim.certification.run`."""
from cosim.certification.run import certify, exit_code

__all__ = ["certify", "exit_code"]
