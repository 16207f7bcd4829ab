# DIOMIX with VDN mixers (Phi = VDN, Psi = VDN + V(s), see docs/diomix.md): diomix.yaml with the
# additive mixers.
base: diomix
name: diomix_vdn
mixer: vdn
option_mixer: vdn_state
mixing_embed_dim: 64             # hidden width of V(s) in Psi
