#!/usr/bin/env bash
# The HTML reports of `dvs run` (the durable scenario: its wide table of changes, plots, camera
# views), `dvs adapt` (its wide table of curves), `dvs sweep` (its tables and plot) and the
# paper's Table II (scenarios/paper_quick.yaml: a column per method) never make the page scroll
# sideways in an 800 px window: images fit the page and every table scrolls in its own box, so
# that a table wider than the page (in a wider font: with only DejaVu Sans installed, the servo
# results are 849 px wide) does not widen it. Looked at as a person would, in headless
# chromium: a script added to a copy of each page lists what reaches past the window's right
# edge.
# usage: report_width.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"
needs chromium python3
cp -r "$SRC/scenarios/robots" robots

pages=()
run durable_run "$DVS" run "$SRC/scenarios/durable.yaml" --world model --out run --quiet
if [ "$rc" -eq 0 ]; then
  pages+=(run/report.html)
elif grep -q "needs the ViSP plugin" durable_run.log; then
  echo "this dvs has no ViSP plugin: no durable run to look at"
else
  bad "dvs run durable.yaml: exit $rc: $(tail -c 300 durable_run.log)"
fi
cat >adapt.yaml <<'YAML'
seed: 1
adaptation:
  robots: [ur5]
  new_samples: [0, 1, 2, 3, 5, 10, 15, 25]
  seeds: 1
  train_samples: 50
  test_samples: 50
YAML
run adapt "$DVS" adapt adapt.yaml --out adapt --quiet
[ "$rc" -eq 0 ] && pages+=(adapt/report.html) || bad "dvs adapt: exit $rc: $(tail -c 300 adapt.log)"
cat >sweep.yaml <<'YAML'
seed: 1
sweep:
  robots: [ur5, xarm6]
  setups: [{marker: tag, cameras: 1}, {marker: cube, cameras: 2}, {marker: cloud, cameras: 2}]
  noise_px: [0.3]
  seeds: 1
YAML
run sweep "$DVS" sweep sweep.yaml --out sweep --quiet
[ "$rc" -eq 0 ] && pages+=(sweep/report.html) || bad "dvs sweep: exit $rc: $(tail -c 300 sweep.log)"
cp "$SRC/scenarios/ur5.yaml" "$SRC/scenarios/paper_quick.yaml" .
run paper "$DVS" run paper_quick.yaml --world model --out paper --quiet
if [ "$rc" -eq 0 ]; then
  pages+=(paper/report.html)
else
  bad "dvs run paper_quick.yaml: exit $rc: $(tail -c 300 paper.log)"
fi

for page in "${pages[@]}"; do
  python3 - "$page" probe.html <<'PY'
import sys
html = open(sys.argv[1]).read()
probe = """<script>
window.addEventListener('load', () => {
  const W = document.documentElement.clientWidth;
  const past = [];
  for (const e of document.querySelectorAll('body *')) {
    const r = e.getBoundingClientRect(), p = e.parentElement.getBoundingClientRect();
    if (r.right > W + 0.5 && p.right <= W + 0.5)  // the outermost element past the edge
      past.push(e.tagName + ' ' + Math.round(r.width) + ' px wide: ' + (e.textContent || '').slice(0, 50));
  }
  const out = document.createElement('pre');
  out.id = 'WIDTH';
  out.textContent = 'window ' + W + ' page ' + document.documentElement.scrollWidth + '\\n' + past.join('\\n');
  document.body.appendChild(out);
});
</script>"""
assert "</body>" in html, "no </body>"
open(sys.argv[2], "w").write(html.replace("</body>", probe + "</body>"))
PY
  timeout 120 chromium --headless --no-sandbox --disable-gpu --window-size=800,2000 --dump-dom \
    "file://$PWD/probe.html" >dom.html 2>chromium.log
  verdict=$(python3 - dom.html <<'PY'
import html, re, sys
m = re.search(r'<pre id="WIDTH">(.*?)</pre>', open(sys.argv[1]).read(), re.S)
if not m:
    print("no measurement (the page did not load?)"); sys.exit(1)
text = html.unescape(m.group(1))
w, page = map(int, re.match(r"window (\d+) page (\d+)", text).groups())
print(text.replace("\n", "; "))
sys.exit(0 if page <= w else 1)
PY
  )
  [ $? -eq 0 ] && ok || bad "$page scrolls sideways at 800 px: $verdict $(tail -c 200 chromium.log)"
  echo "$page: $verdict"
done
finish
