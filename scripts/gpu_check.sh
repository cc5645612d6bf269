#!/usr/bin/env bash
# The GPU figures of docs/performance.md, in one prepared run on a CUDA machine
# (one GPU, ~15 minutes): the bench, vgg training images/s at batch 64 against the model-only
# upper bound, and the wall time of a 10-fold vgg sweep on the full-size synthetic MPO.
#   bash scripts/gpu_check.sh [OUT_DIR]
set -euo pipefail
out=${1:-gpu_check}
mkdir -p "$out"
py=${PY:-python3}
nvidia-smi --query-gpu=name,memory.total --format=csv | tee "$out/gpu.txt"
$py -m mpo_lightning.bench json="$out/bench.json" | tee "$out/bench.txt" || true
$py - <<'PY' | tee "$out/step.txt"
import time, torch, torch.nn.functional as F
from mpo_lightning.models import create
net = create("vgg").cuda().to(memory_format=torch.channels_last)
opt = torch.optim.SGD(net.parameters(), lr=1e-4, momentum=0.9)
x = torch.rand(64, 1, 32, 384, device="cuda").contiguous(memory_format=torch.channels_last)
y = torch.randint(0, 6, (64,), device="cuda")
torch.backends.cudnn.benchmark = True
def step():
    with torch.autocast("cuda", torch.bfloat16):
        loss = F.cross_entropy(net(x), y)
    opt.zero_grad(set_to_none=True); loss.backward(); opt.step()
for _ in range(20): step()
torch.cuda.synchronize(); t = time.perf_counter()
for _ in range(200): step()
torch.cuda.synchronize()
print(f"vgg bf16 train step, batch 64, model only: {200 * 64 / (time.perf_counter() - t):.0f} img/s")
PY
# The framework's own figure on the same GPU: a 10-fold sweep of the full-size set. EPOCHS
# (default: the paper's recipe, early stopping included) caps it where a session's device
# time is short; the sweep's per-fold wall_s in metrics.json then gives the per-epoch cost.
epochs=${EPOCHS:+trainer.max_epochs=$EPOCHS}
/usr/bin/time -f "full-size 10-fold vgg sweep: %e s" $py -m mpo_lightning.train -m fold=0..9 \
    data.preset=full experiment_name=gpu_check paths.output_root="$out/runs" $epochs 2>&1 \
    | tail -20 | tee "$out/sweep.txt"
