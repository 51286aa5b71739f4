"""``crater-infer init``."""

HELP = "write a campaign folder to fill in"
NEEDS_JAX = False  # reads and checks files: no JAX to set up


def add_arguments(p) -> None:
    """The options of ``crater-infer init``."""
    p.add_argument("folder", help="the new campaign folder (never an existing one)")


def run(args) -> int:
    from ...campaign.template import write_template

    folder = write_template(args.folder)
    print(
        f"wrote {folder}: impacts.csv (its headers and units), campaign.toml, materials.csv "
        f"and README.md (the columns); fill in impacts.csv, then crater-infer validate {folder}"
    )
    return 0
