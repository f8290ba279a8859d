#!/usr/bin/env bash
# The report's LaTeX tables fit an article's text width: every `*.tex` of the
# report folder (default reports/) is set alone in a minimal article (10 pt, letter paper,
# the standard classes' 345 pt text width) by pdflatex; the log must show no
# "Overfull \hbox" and the table's measured width must not exceed \textwidth.
# Prints each table's width in pt. pdflatex (texlive-latex-base, booktabs and xcolor from
# texlive-latex-recommended) is installed with apt when missing and running as root, as
# pipelines/slurm/test-slurm.sh installs slurm; otherwise the check is skipped, loudly.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-reports}

have_tex() { command -v pdflatex >/dev/null 2>&1 && kpsewhich booktabs.sty >/dev/null 2>&1 && kpsewhich xcolor.sty >/dev/null 2>&1; }
if ! have_tex; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "latex-test: installing pdflatex (texlive-latex-base, texlive-latex-recommended) with apt"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends texlive-latex-base texlive-latex-recommended >/dev/null \
      || { apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends texlive-latex-base texlive-latex-recommended >/dev/null; }
  else
    echo "latex-test: SKIPPED: pdflatex with booktabs and xcolor is not installed and this is not root (apt-get install texlive-latex-base texlive-latex-recommended)"
    exit 0
  fi
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
shopt -s nullglob
tables=("$dir"/*.tex)
[ ${#tables[@]} -gt 0 ] || { echo "latex-test: no .tex table in $dir" >&2; exit 1; }
fail=0
for f in "${tables[@]}"; do
  name=$(basename "$f")
  cp "$f" "$work/$name"
  cat > "$work/doc.tex" <<TEX
\documentclass[10pt,letterpaper]{article}
\usepackage{booktabs}
\usepackage{xcolor}
\begin{document}
\newsavebox{\tablebox}
\sbox{\tablebox}{\input{$name}}
\typeout{EXOCAL-WIDTH \the\wd\tablebox\space of \the\textwidth}
\noindent\input{$name}
\end{document}
TEX
  if ! (cd "$work" && pdflatex -interaction=nonstopmode -halt-on-error -no-shell-escape doc.tex >/dev/null 2>&1); then
    echo "latex-test: $f does not compile:"; sed -n '/^!/,+5p' "$work/doc.log"; fail=1; continue
  fi
  width=$(sed -n 's/^EXOCAL-WIDTH //p' "$work/doc.log")
  if grep -q "Overfull \\\\hbox" "$work/doc.log"; then
    echo "latex-test: $f is wider than the text: $width"; grep -A1 "Overfull \\\\hbox" "$work/doc.log" | head -4; fail=1
  else
    echo "latex-test: $f fits: $width"
  fi
done
exit $fail
