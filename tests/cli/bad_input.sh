#!/usr/bin/env bash
# Bad input through the dvs binary (issue 2, "Bad input"): every malformed dataset or model
# makes `dvs learn` / `dvs eval` exit non-zero with a message naming the file (and, for
# datasets, the line), and write no output file; too few samples says how many are needed;
# degenerate data (a joint that never moves, a feature seen once) neither crashes nor hangs,
# and the learner says what it could not identify.
# usage: bad_input.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"

passed=0
failed=0
ok() { passed=$((passed + 1)); }
bad() {
  failed=$((failed + 1))
  echo "FAIL: $*"
}

# run NAME CMD...: runs CMD with a time limit; leaves $rc, and stderr+stdout in NAME.log.
run() {
  local name=$1
  shift
  timeout 300 "$@" >"$name.log" 2>&1
  rc=$?
}

# expect_error NAME FILE LINE OUT CMD...: CMD must fail cleanly (non-zero, no crash, no hang),
# print FILE (unless "-"; and FILE:LINE: when LINE is not "-"), and leave no OUT (nor a temporary beside it).
expect_error() {
  local name=$1 file=$2 line=$3 out=$4
  shift 4
  run "$name" "$@"
  if [ "$rc" -eq 0 ]; then
    bad "$name: exit code 0 on bad input"
  elif [ "$rc" -eq 124 ]; then
    bad "$name: timed out"
  elif [ "$rc" -ge 128 ]; then
    bad "$name: crashed (exit $rc)"
  else
    ok
  fi
  if [ "$file" = "-" ]; then
    :
  elif [ "$line" = "-" ]; then
    grep -qF -- "$file" "$name.log" && ok || bad "$name: message does not name $file: $(head -c 400 "$name.log")"
  else
    grep -qF -- "$file:$line:" "$name.log" && ok ||
      bad "$name: message does not name $file:$line: $(head -c 400 "$name.log")"
  fi
  if [ "$out" != "-" ]; then
    if ls "$out"* >/dev/null 2>&1; then bad "$name: wrote $(ls "$out"*)"; else ok; fi
  fi
}

# ---- good inputs
"$DVS" synth --out good.jsonl --truth-out truth.json --robot ur5 --cameras 2 --features 12 --samples 30 \
  --noise 0.3 --seed 3 --quiet || { echo "dvs synth failed"; exit 1; }
n=$(wc -l <good.jsonl)
next=$((n + 1))

# bad datasets: the good file with one bad line appended (at line $next), or a bad header.
with_line() { { cat good.jsonl; printf '%s\n' "$2"; } >"$1"; }
with_line malformed.jsonl '{"q":[0,0,0,0,0,0],"obs":[[0,1,2,'
sed '1s/durablevs-dataset\/1/durablevs-dataset\/9/' good.jsonl >wrongtag.jsonl
with_line nan.jsonl '{"q":[0,NaN,0,0,0,0],"obs":[]}'
with_line inf.jsonl '{"q":[0,0,0,0,0,1e999],"obs":[]}'
with_line infpix.jsonl '{"q":[0,0,0,0,0,0],"obs":[[0,1,-1e999,3]]}'
with_line joints.jsonl '{"q":[0,0,0,0,0,0,0],"obs":[]}'
with_line camera.jsonl '{"q":[0,0,0,0,0,0],"obs":[[2,1,100,100]]}'
with_line feature.jsonl '{"q":[0,0,0,0,0,0],"obs":[[0,12,100,100]]}'
: >empty.jsonl

for f in malformed nan inf infpix joints camera feature; do
  expect_error "learn_$f" "$f.jsonl" "$next" "out_$f.json" "$DVS" learn --data "$f.jsonl" --out "out_$f.json" --quiet
  expect_error "eval_$f" "$f.jsonl" "$next" - "$DVS" eval --model truth.json --data "$f.jsonl"
done
expect_error learn_wrongtag wrongtag.jsonl 1 out_wrongtag.json "$DVS" learn --data wrongtag.jsonl --out out_wrongtag.json --quiet
expect_error eval_wrongtag wrongtag.jsonl 1 - "$DVS" eval --model truth.json --data wrongtag.jsonl
expect_error learn_empty empty.jsonl - out_empty.json "$DVS" learn --data empty.jsonl --out out_empty.json --quiet
expect_error eval_empty empty.jsonl - - "$DVS" eval --model truth.json --data empty.jsonl
expect_error learn_missing missing.jsonl - out_missing.json "$DVS" learn --data missing.jsonl --out out_missing.json --quiet

# bad models for dvs eval
size=$(wc -c <truth.json)
head -c $((size / 2)) truth.json >truncated.json
{ head -c $((size / 2)) truth.json; printf '\001\377garbage'; tail -c +$((size / 2 + 10)) truth.json; } >corrupt.json
sed 's/durablevs-model\/1/durablevs-model\/0/' truth.json >wrongtag.json
sed '0,/"fx": [0-9.e+-]*/s//"fx": 1e999/' truth.json >infmodel.json
sed '0,/"fx": [0-9.e+-]*/s//"fx": NaN/' truth.json >nanmodel.json
: >empty.json
for f in truncated corrupt wrongtag infmodel nanmodel empty; do
  expect_error "eval_model_$f" "$f.json" - - "$DVS" eval --model "$f.json" --data good.jsonl
done
# a model that does not fit the dataset
"$DVS" synth --out seven.jsonl --truth-out seven.json --robot baxter --cameras 2 --features 12 --samples 12 --seed 4 --quiet
expect_error eval_mismatch good.jsonl - - "$DVS" eval --model seven.json --data good.jsonl
# the same arm, cameras and features in images of another size: the model's pixels are not these
"$DVS" synth --out wide.jsonl --robot ur5 --cameras 2 --features 12 --samples 12 --width 800 --height 600 \
  --seed 4 --quiet
expect_error eval_image_size wide.jsonl - - "$DVS" eval --model truth.json --data wide.jsonl
if grep -q "800x600 images" eval_image_size.log && grep -q "640x480" eval_image_size.log; then ok; else
  bad "eval_image_size: the message does not give both image sizes: $(cat eval_image_size.log)"
fi

# ---- too few samples: says how many are needed
"$DVS" synth --out few.jsonl --robot ur5 --cameras 2 --features 12 --samples 4 --seed 5 --quiet
expect_error learn_few - - out_few.json "$DVS" learn --data few.jsonl --out out_few.json --quiet
if grep -qiE "need|at least|requires" learn_few.log && grep -qE "[0-9]" learn_few.log; then ok; else
  bad "learn_few: does not say how many samples are needed: $(cat learn_few.log)"
fi

# ---- degenerate data: no crash, no hang, says what cannot be identified
# (a) joint 3 never moves. The data is generated here, with awk, from a UR5 seen by two
# cameras: FORMATS.md's model written out (DH chain, features on the flange, pinhole).
awk -v seed=7 -v samples=40 -v fixed=3 'function mul(A, B, C,   i, j, k, s) {
    for (i = 0; i < 4; i++) for (j = 0; j < 4; j++) { s = 0; for (k = 0; k < 4; k++) s += A[i*4+k] * B[k*4+j]; C[i*4+j] = s }
  }
  function copy(A, B,   i) { for (i = 0; i < 16; i++) B[i] = A[i] }
  function dh(t, d, a, al, A) {
    A[0] = cos(t); A[1] = -sin(t)*cos(al); A[2] = sin(t)*sin(al); A[3] = a*cos(t)
    A[4] = sin(t); A[5] = cos(t)*cos(al); A[6] = -cos(t)*sin(al); A[7] = a*sin(t)
    A[8] = 0; A[9] = sin(al); A[10] = cos(al); A[11] = d
    A[12] = 0; A[13] = 0; A[14] = 0; A[15] = 1
  }
  function fk(q, T,   i, A, C) {
    for (i = 0; i < 16; i++) T[i] = (i % 5 == 0)
    for (i = 0; i < 6; i++) { dh(q[i], D[i], AA[i], AL[i], A); mul(T, A, C); copy(C, T) }
  }
  function gauss() { return sqrt(-2 * log(1 - rand())) * cos(6.283185307179586 * rand()) }
  function lookat(c, px, py, pz, tx, ty, tz,   zx, zy, zz, nz, xx, xy, xz, nx, yx, yy, yz) {
    zx = tx - px; zy = ty - py; zz = tz - pz; nz = sqrt(zx*zx + zy*zy + zz*zz); zx /= nz; zy /= nz; zz /= nz
    xx = zy; xy = -zx; xz = 0; nx = sqrt(xx*xx + xy*xy); xx /= nx; xy /= nx   # z x (0,0,1)
    yx = zy*xz - zz*xy; yy = zz*xx - zx*xz; yz = zx*xy - zy*xx                  # z x x
    R[c,0] = xx; R[c,1] = xy; R[c,2] = xz; R[c,3] = yx; R[c,4] = yy; R[c,5] = yz; R[c,6] = zx; R[c,7] = zy; R[c,8] = zz
    P[c,0] = px; P[c,1] = py; P[c,2] = pz
  }
  BEGIN {
    srand(seed); pi = 3.141592653589793
    split("0.089159 0 0 0.10915 0.09465 0.0823", d0, " "); split("0 -0.425 -0.39225 0 0 0", a0, " ")
    split("1.5707963267948966 0 0 1.5707963267948966 -1.5707963267948966 0", al0, " ")
    split("0 -1.9 1.9 -1.6 -1.57 0", h0, " ")
    for (i = 0; i < 6; i++) { D[i] = d0[i+1]; AA[i] = a0[i+1]; AL[i] = al0[i+1]; home[i] = h0[i+1] }
    for (j = 0; j < 12; j++) { F[j,0] = 0.04*(2*rand()-1); F[j,1] = 0.04*(2*rand()-1); F[j,2] = 0.06 + 0.03*(2*rand()-1) }
    fk(home, T); ex = T[3]; ey = T[7]; ez = T[11]
    lookat(0, ex + 0.9, ey + 0.7, ez + 0.5, ex, ey, ez)
    lookat(1, ex - 0.6, ey + 1.0, ez + 0.6, ex, ey, ez)
    f = 800; W = 640; H = 480
    print "{\"format\":\"durablevs-dataset/1\",\"dof\":6,\"features\":12,\"cameras\":[{\"name\":\"a\",\"width\":640,\"height\":480},{\"name\":\"b\",\"width\":640,\"height\":480}]}"
    for (s = 0; s < samples; s++) {
      for (i = 0; i < 6; i++) q[i] = home[i] + (i == fixed ? 0 : 0.25 * gauss())
      fk(q, T)
      line = sprintf("{\"q\":[%.12g,%.12g,%.12g,%.12g,%.12g,%.12g],\"obs\":[", q[0], q[1], q[2], q[3], q[4], q[5])
      sep = ""
      for (c = 0; c < 2; c++) for (j = 0; j < 12; j++) {
        wx = T[0]*F[j,0] + T[1]*F[j,1] + T[2]*F[j,2] + T[3] - P[c,0]
        wy = T[4]*F[j,0] + T[5]*F[j,1] + T[6]*F[j,2] + T[7] - P[c,1]
        wz = T[8]*F[j,0] + T[9]*F[j,1] + T[10]*F[j,2] + T[11] - P[c,2]
        X = R[c,0]*wx + R[c,1]*wy + R[c,2]*wz; Y = R[c,3]*wx + R[c,4]*wy + R[c,5]*wz; Z = R[c,6]*wx + R[c,7]*wy + R[c,8]*wz
        if (Z <= 0.05) continue
        u = f*X/Z + W/2 + 0.3*gauss(); v = f*Y/Z + H/2 + 0.3*gauss()
        if (u < 0 || v < 0 || u > W - 1 || v > H - 1) continue
        line = line sep sprintf("[%d,%d,%.4f,%.4f]", c, j, u, v); sep = ","
      }
      print line "]}"
    }
  }' >fixed_joint.jsonl
# The generator must be right for the test to mean anything: most features seen by both cameras.
obs=$(grep -o '\[[01],[0-9]*,' fixed_joint.jsonl | wc -l)
[ "$obs" -ge $((40 * 20)) ] && ok || bad "fixed_joint.jsonl: only $obs detections generated"
run learn_fixed_joint "$DVS" learn --data fixed_joint.jsonl --out fixed_joint_model.json
if [ "$rc" -eq 124 ] || [ "$rc" -ge 128 ]; then bad "learn_fixed_joint: hung or crashed (exit $rc)"; else ok; fi
grep -qiE "joint 3.*(identif|never moves)" learn_fixed_joint.log && ok ||
  bad "learn_fixed_joint: does not say that joint 3 cannot be identified: $(tail -c 600 learn_fixed_joint.log)"
if [ "$rc" -eq 0 ]; then
  # whatever it learned must still be a valid model that predicts its own training data
  run eval_fixed_joint "$DVS" eval --model fixed_joint_model.json --data fixed_joint.jsonl --json
  [ "$rc" -eq 0 ] && ok || bad "eval_fixed_joint: the learned model cannot be evaluated: $(cat eval_fixed_joint.log)"
  # noise 0.3 px per axis: the noise floor's mean Euclidean error is 0.3 sqrt(pi/2) = 0.376 px
  mean=$(awk '/"overall"/ { o = 1 } o && /"mean"/ { gsub(/[^0-9.eE+-]/, "", $2); print $2; exit }' eval_fixed_joint.log)
  awk -v m="$mean" 'BEGIN { exit !(m > 0 && m < 0.6) }' && ok ||
    bad "eval_fixed_joint: training error $mean px, expected below 0.6 px (noise floor 0.376 px)"
fi

# (b) feature 11 is seen once: drop every observation of it but the first.
awk 'NR == 1 { print; next }
  { out = ""; rest = $0
    while (match(rest, /\[[0-9]+,11,[^]]*\]/)) {
      pre = substr(rest, 1, RSTART - 1); m = substr(rest, RSTART, RLENGTH); rest = substr(rest, RSTART + RLENGTH)
      if (seen++) { sub(/,$/, "", pre); if (pre ~ /\[$/) sub(/^,/, "", rest); m = "" }
      out = out pre m
    }
    print out rest }' good.jsonl >seen_once.jsonl
once=$(grep -o '\[[0-9]*,11,' seen_once.jsonl | wc -l)
[ "$once" -eq 1 ] && ok || bad "seen_once.jsonl: feature 11 is seen $once times, expected 1"
run seen_once_valid "$DVS" eval --model truth.json --data seen_once.jsonl
[ "$rc" -eq 0 ] && ok || bad "seen_once.jsonl is not a valid dataset: $(cat seen_once_valid.log)"
run learn_seen_once "$DVS" learn --data seen_once.jsonl --out seen_once_model.json
if [ "$rc" -eq 124 ] || [ "$rc" -ge 128 ]; then bad "learn_seen_once: hung or crashed (exit $rc)"; else ok; fi
grep -qiE "feature 11.*(identif|seen)" learn_seen_once.log && ok ||
  bad "learn_seen_once: does not say that feature 11 cannot be identified: $(tail -c 600 learn_seen_once.log)"

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
