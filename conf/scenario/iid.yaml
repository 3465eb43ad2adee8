# Normalised i.i.d. scenario of the single-hop DRL literature: every link CN(0, 1), unit path loss,
# sigma^2 = 1 and P_t = 10^(snr_db / 10). M = N = K = 4 (and I = 1) where the top-level keys hop, users,
# antennas, ris_elements are absent; when present (train.yaml sets them) they win.
name: iid
kind: iid
num_hops: ${oc.select:hop,1}
users: ${oc.select:users,4}
antennas: ${oc.select:antennas,4}
ris_elements: ${oc.select:ris_elements,4}
snr_db: 30.0
dtype: complex64
