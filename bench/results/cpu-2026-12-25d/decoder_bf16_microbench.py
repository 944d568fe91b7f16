"""The decoder's forward + backward on 256 rows, float32 against bfloat16 autocast, one thread."""
import time
import torch
from warpduel.policy import MotorDecoder
torch.set_num_threads(1)
dec = MotorDecoder(266, 51, 8, (256, 256))
x = torch.randn(256, 266)
def step(ctx):
    with ctx:
        out = dec(x)
        loss = out.float().square().mean()
    loss.backward()
for name, ctx in (("fp32", torch.autocast("cpu", enabled=False)), ("bf16", torch.autocast("cpu", dtype=torch.bfloat16))):
    for _ in range(5):
        step(ctx)
    t = time.perf_counter()
    for _ in range(40):
        step(ctx)
    print(name, (time.perf_counter() - t) / 40 * 1e3, "ms")
