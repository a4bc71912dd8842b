# Sourced by the cpu-ab scripts: ab_build REV KIND NAME builds cargo target NAME of KIND (--bin
# or --example, package lodestone-mapping) at revision REV, in a temporary git worktree, and in
# the working tree as it is, and copies them to "$tmp/NAME-old" and "$tmp/NAME-new". Sets
# `tmp` (a temporary directory, removed with the worktree on exit).
ab_build() {
  local rev="$1" kind="$2" name="$3" dir
  tmp="$(mktemp -d)"
  trap 'git worktree remove --force "$tmp/old" 2>/dev/null || true; rm -rf "$tmp"' EXIT
  git worktree add -q --detach "$tmp/old" "$rev"
  echo "building $rev and the working tree" >&2
  (cd "$tmp/old" && CARGO_TARGET_DIR="$tmp/target-old" cargo build --release -q -p "$([ "$kind" = --example ] && echo lodestone-labs || echo lodestone-mapping)" "$kind" "$name")
  cargo build --release -q -p "$([ "$kind" = --example ] && echo lodestone-labs || echo lodestone-mapping)" "$kind" "$name"
  dir=$([ "$kind" = --example ] && echo release/examples || echo release)
  cp "$tmp/target-old/$dir/$name" "$tmp/$name-old"
  cp "target/$dir/$name" "$tmp/$name-new"
}
