"""Analysis on top of the certificates and the exact spectra: delay brackets and delay studies.

:mod:`~tvof_control.analysis.bracket` brackets the largest stable time-varying delay between
an LMI certificate and a destabilizing admissible delay signal (a Floquet witness);
:mod:`~tvof_control.analysis.delays` computes the certified and exact delay margins of an
observer gain over a grid of delay-rate bounds, as a result object (:class:`DelayStudy`)
that plotting draws; :mod:`~tvof_control.analysis.sampling` certifies the largest sampling
period of sampled links (the input-delay approach) with an exact upper bound."""

from .bracket import (
    DelayBracket,
    DelayWitness,
    bracket_study,
    delay_bracket,
    delay_bracket_system,
    floquet_multiplier,
)
from .delays import BRACKET_TOL, DelayStudy, delay_study, estimate_certification_cost
from .sampling import SampledMargin, max_sampling_period, sampled_spectral_radius

__all__ = [
    "DelayBracket",
    "DelayWitness",
    "bracket_study",
    "delay_bracket",
    "delay_bracket_system",
    "floquet_multiplier",
    "BRACKET_TOL",
    "DelayStudy",
    "delay_study",
    "estimate_certification_cost",
    "SampledMargin",
    "max_sampling_period",
    "sampled_spectral_radius",
]
