# Normalised i.i.d. scenario of the single-hop DRL literature: every link CN(0, 1), unit path loss,
# sigma^2 = 1 and P_t = 10^(snr_db / 10). Sizes come from the top-level keys; the literature setting is
# M = N = K = 4, I = 1:  scenario=iid hop=1 users=4 antennas=4 ris_elements=4  (or experiment=iid_literature).
name: iid
kind: iid
num_hops: ${hop}
users: ${users}
antennas: ${antennas}
ris_elements: ${ris_elements}
snr_db: 30.0        # P_t / sigma^2 in dB
direct_link: true   # false: w = 0 exactly (no BS-user link; experiment=huang2020)
phase_bits: ${oc.select:phase_bits,0}              # RIS phase resolution b (0 = continuous, the paper)
ris_amplitude: ${oc.select:ris_amplitude,ideal}  # ideal (|theta| = 1) | practical (Abeywickrama et al. 2020)
subcarriers: ${oc.select:subcarriers,1}  # S OFDM subcarriers (1 = narrowband; geometric only, ris_thz.channel.wideband)
ris_ttd: ${oc.select:ris_ttd,false}       # true-time-delay RIS elements (subcarriers > 1): the phase scales with f_s / f_c
dtype: complex64
