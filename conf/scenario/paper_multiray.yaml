# The paper's scenario with the multi-ray small-scale model of eqs. modelthz1, modelthz4-5 instead of Rician
# fading: LoS plus 3 single-bounce rays per link off rough plaster (n = 2.24 - 0.025j, sigma = 0.05 mm).
defaults:
  - paper
  - _self_
name: paper_multiray
small_scale: multiray
num_scatterers: 3
scatterer_refractive_index: 2.24
scatterer_extinction: 0.025
scatterer_roughness_m: 5.0e-5
