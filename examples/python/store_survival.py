"""Read a study store into pandas and plot the survival rate against gravity (matplotlib).

    python examples/python/store_survival.py [results/spheropod.sqlite] [--out survival.png]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import spheropod  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("store", nargs="?", default="results/spheropod.sqlite")
    p.add_argument("--out", default="survival.png")
    a = p.parse_args(argv)

    df = spheropod.read_store(a.store)  # a pandas DataFrame, one row per trial
    rate = df.groupby(["force_cap", "gravity"])["survivor"].mean().rename("survival").reset_index()
    print(rate.to_string(index=False))

    fig, ax = plt.subplots(figsize=(6, 4))
    for cap, group in rate.groupby("force_cap"):
        ax.plot(group["gravity"], 100 * group["survival"], marker="o", label=f"a_max = {cap:g} N/kg")
    ax.set_xlabel("gravity g, m/s²")
    ax.set_ylabel("survivors, % of trials")
    ax.set_ylim(-5, 105)
    ax.set_title(f"Survival against gravity ({len(df)} trials)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")
    return rate


if __name__ == "__main__":
    main()
