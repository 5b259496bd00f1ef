#!/usr/bin/env bash
# Size report of the firmware images (examples/firmware, docs/firmware.md).
# Usage: scripts/firmware-size.sh PRODUCTION.elf [REPLAY.elf]
#
# For each image: text/data/bss, flash (text + data), and the controller step: the code of
# magctl_control_step and of every function it reaches through calls and tail calls (found in
# the disassembly, so it does not depend on what the compiler chose to inline). C++ functions
# (the controller, observer, law, limiter, Eigen) count against the step budget; C library
# functions it reaches (libm's tanhf for a Tanh switching function, errno helpers) are listed
# apart. Fails (status 1) when the production image
#   - needs more than 8192 B of flash,
#   - has a step of more than 1024 B (its whole call graph),
#   - or either image links heap or exception support.
# The replay image's size is reported for information only.
set -euo pipefail
production=${1:?usage: firmware-size.sh PRODUCTION.elf [REPLAY.elf]}
replay=${2:-}
flash_budget=8192
step_target=1024
step_limit=1024
fail=0

# step_report ELF: prints "CXX_BYTES C_BYTES C_LIST" for the closure of magctl_control_step.
step_report() {
  local elf=$1
  arm-none-eabi-objdump -d --no-show-raw-insn "$elf" | awk -v sizes=<(arm-none-eabi-nm -S --defined-only "$elf") '
    BEGIN {
      while ((getline line < sizes) > 0) {
        n = split(line, w, " ")
        if (n == 4 && w[3] ~ /^[TtWw]$/) { size[w[4]] = strtonum_hex(w[2]); addr[w[4]] = w[1] }
      }
    }
    function strtonum_hex(h,   i, v, c) {
      v = 0; h = tolower(h)
      for (i = 1; i <= length(h); i++) { c = index("0123456789abcdef", substr(h, i, 1)) - 1; v = v * 16 + c }
      return v
    }
    /^[0-9a-f]+ <[^>]+>:$/ { fn = $2; gsub(/[<>:]/, "", fn); next }
    fn != "" && /\t(bl|blx|b|b\.[nw]|b[a-z][a-z]|b[a-z][a-z]\.[nw])\t[0-9a-f]+ <[^>+]+>$/ {
      callee = $NF; gsub(/[<>]/, "", callee)
      if (callee != fn) edges[fn] = edges[fn] " " callee
    }
    END {
      queue[1] = "magctl_control_step"; head = 1; tail = 1; seen["magctl_control_step"] = 1
      if (!("magctl_control_step" in size)) { print "0 0 -"; exit }
      while (head <= tail) {
        f = queue[head++]
        n = split(edges[f], cs, " ")
        for (i = 1; i <= n; i++) if (!(cs[i] in seen)) { seen[cs[i]] = 1; queue[++tail] = cs[i] }
      }
      cxx = 0; c = 0; list = ""
      for (f in seen) {
        if (!(f in size) || (addr[f] in counted)) continue
        counted[addr[f]] = 1
        if (f == "magctl_control_step" || f ~ /^_Z/) cxx += size[f]
        else { c += size[f]; list = list (list == "" ? "" : ",") f ":" size[f] }
      }
      print cxx, c, (list == "" ? "-" : list)
    }'
}

# report NAME ELF: prints the figures; sets flash_of, step_of; checks heap/exception symbols.
report() {
  local name=$1 elf=$2 text data bss cxx c list
  read -r text data bss < <(arm-none-eabi-size -B "$elf" | awk 'NR == 2 {print $1, $2, $3}')
  flash_of=$((text + data))
  read -r cxx c list < <(step_report "$elf")
  step_of=$cxx
  echo "$name: $elf"
  echo "  text ${text} B, data ${data} B, bss ${bss} B; flash (text + data) ${flash_of} B"
  echo "  step: magctl_control_step and the C++ code it reaches: ${cxx} B"
  [ "$list" = "-" ] || echo "        C library code it reaches, not counted: ${c} B (${list//,/, })"
  if arm-none-eabi-nm "$elf" |
      grep -qwE 'malloc|calloc|realloc|free|_malloc_r|_free_r|_sbrk|_Znwj|_Znaj|__cxa_allocate_exception|__cxa_throw|__gxx_personality_v0'; then
    echo "  FAIL: heap or exception support is linked in"
    fail=1
  else
    echo "  heap and exception support: not linked"
  fi
}

report "production image" "$production"
if [ "$step_of" -eq 0 ]; then
  echo "  FAIL: magctl_control_step not found"
  fail=1
elif [ "$step_of" -gt "$step_limit" ]; then
  echo "  FAIL: the step is ${step_of} B, over the ${step_limit} B regression limit by $((step_of - step_limit)) B"
  fail=1
elif [ "$step_of" -gt "$step_target" ]; then
  echo "  step: target ${step_target} B MISSED by $((step_of - step_target)) B (regression limit ${step_limit} B)"
else
  echo "  step within the ${step_target} B target"
fi
if [ "$flash_of" -gt "$flash_budget" ]; then
  echo "  FAIL: flash ${flash_of} B, over the ${flash_budget} B target by $((flash_of - flash_budget)) B"
  fail=1
else
  echo "  flash within the ${flash_budget} B target ($((flash_budget - flash_of)) B to spare)"
fi
if [ -n "$replay" ]; then
  report "replay image (for information)" "$replay"
fi
exit $fail
