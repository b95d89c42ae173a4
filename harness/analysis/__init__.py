"""Frequency-domain analysis of a closed loop: stability margins at a loop break point and handling
qualities of the pitch-attitude response, by linearisation (:mod:`harness.analysis.linear`) and by
frequency sweeps in the nonlinear simulation (:mod:`harness.analysis.sweep`); python-control holds the
systems and computes the margins (:mod:`harness.analysis.margins`, :mod:`harness.analysis.handling`)."""
