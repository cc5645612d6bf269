"""``python -m mpo_lightning.models``: parameter counts of every model, 1 and 2 input channels."""

from . import MODELS, count_parameters, create


def main() -> None:
    print(f"{'model':16s} {'1 channel':>12s} {'2 channels':>12s}")
    for name in MODELS:
        counts = [count_parameters(create(name, in_channels=c)) for c in (1, 2)]
        print(f"{name:16s} {counts[0]:>12,d} {counts[1]:>12,d}")


if __name__ == "__main__":
    main()
