"""Session 17 experiment (kept as the record of what was run, not a tool): a player file whose motor
decoder is (1 - beta) * the pretrained decoder + beta * the player's co-trained one.

    python3 mix_decoder.py PLAYER.pt DECODER_SOURCE.pt OUT.pt BETA

beta 0 is the pretrained decoder (swap_decoder.py), 1 the player unchanged. The branch tr_boxing_w
applied the same mix (beta 0.75) to both policies of tr_boxing_f's checkpoint at iteration 869.
"""
import sys

import torch

src, dec, dst, beta = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
p = torch.load(src, map_location="cpu", weights_only=False)
d = torch.load(dec, map_location="cpu", weights_only=False)
sd = p["state_dict"]
for k, v in d["state_dict"].items():
    key = "decoder." + k
    cur = sd[key]
    sd[key] = ((1 - beta) * v.to(torch.float32) + beta * cur.to(torch.float32)).to(cur.dtype)
torch.save(p, dst)
