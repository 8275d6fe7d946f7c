#!/bin/bash
# Repeat the packed HIL reproducibility test: bench/hil_repeat.sh TREE N OUT. Each run's two summaries'
# paths, expired commands, superseded and on-air frames go to OUT/res; failing runs' directories are kept.
out=$(realpath -m "$3"); n=$2; cd "$1"; mkdir -p "$out"
for i in $(seq 1 $n); do
  bt=$(mktemp -d)
  .venv/bin/pytest -q -n 0 -p no:cacheprovider --basetemp=$bt "tests/hil/test_hil_runs.py::test_packed_mode_runs_over_one_broadcast_a_step_reproducibly" > $out/log$i 2>&1
  r=FAIL; grep -q "1 passed" $out/log$i && r=pass
  d=$(ls -d $bt/test_packed*0)
  f=$(for x in a b; do python3 -c "
import json; s=json.load(open('$d/$x/summary.json')); h=s['hil']; g=h['gateway']
print(s['path_length_cm'], 'exp', g['commands_expired'], 'sup', h['superseded'], 'fr', h['radio']['frames'], 'fm', h['frames_missing'], 'rm', h['reports_missing'], end=' | ')" 2>/dev/null; done)
  echo "$i $r $f $(uptime | sed 's/.*average://')" >> $out/res
  if [ $r = pass ]; then rm -rf $bt; else mv $bt $out/fail$i; fi
done
