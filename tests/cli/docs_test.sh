#!/usr/bin/env bash
# Every binary has a man page that formats cleanly and names each of its options, and
# every guisectl subcommand answers --help.
. "$(dirname "$0")/lib.sh"
cd "$GUISE_SOURCE_DIR" || exit 1
for page in docs/man/guised.1 docs/man/guisectl.1; do
  if command -v groff >/dev/null; then
    warnings=$(groff -man -ww -z "$page" 2>&1)
    check "$page formats without warnings ${warnings}" test -z "$warnings"
  fi
done
for opt in $("$GUISED" --help | grep -oE -- '--[a-z][a-z-]+' | sort -u); do
  [ "$opt" = --help ] || [ "$opt" = --version ] && continue
  escaped=$(printf '%s' "$opt" | sed 's/-/\\-/g')  # groff writes - as \-
  check "guised.1 documents $opt" grep -qF -- "$escaped" docs/man/guised.1
done
for sub in status pause resume reload get set preview calibrate subscribe replay track annotate \
           "avatar list" "avatar use" "avatar import" "avatar remove"; do
  # shellcheck disable=SC2086
  check "guisectl $sub --help" sh -c "\"$GUISECTL\" $sub --help | grep -q 'Usage: .*$sub'"
  first=${sub%% *}
  check "guisectl.1 documents $first" grep -q "$first" docs/man/guisectl.1
done
finish
