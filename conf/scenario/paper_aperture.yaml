# Physically motivated variant of the paper's scenario: RIS elements with their physical aperture
# (plate model, gain 4 pi A cos(theta) / lambda^2 per side, A = (2 lambda)^2) instead of isotropic elements,
# and a blocked direct BS-user link (40 dB extra loss), the regime where RIS hops actually matter.
defaults:
  - paper
  - _self_
name: paper_aperture
element_model: aperture
direct_blockage_db: 40.0
