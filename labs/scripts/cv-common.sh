# Sourced by the cross-validation scripts (cv-surveys.sh, cv-paired.sh), from the repository's
# root: checks the floor directory (FLOOR, default the public dataset's site1/F1), builds
# `examples/pf_floor` and sets `floor`, `bin` (pf_floor's path) and `tmp` (a temporary
# directory, removed on exit).
floor="${FLOOR:-../shared/data/ilc/site1/F1}"
[ -d "$floor" ] || { echo "no floor directory at $floor (the public dataset is not here)" >&2; exit 1; }
cargo build --release -q -p lodestone-labs --example pf_floor
bin=target/release/examples/pf_floor
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
