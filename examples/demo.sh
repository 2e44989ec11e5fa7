#!/usr/bin/env bash
# The main job on bundled files: forward kinematics and a NIST sphere fit, then the paper's
# whole procedure on a virtual ROMER arm that has the paper's reported errors:
# plan -> simulate -> calibrate (paper and model) -> simulate-sphere -> verify.
# Outputs go to out/demo/ (override with OUT=...).
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== building armcal (release): a first build on a fresh 2-core machine takes some minutes;"
echo "   cargo shows each crate as it compiles"
cargo build --release -p armcal-cli
armcal=${CARGO_TARGET_DIR:-target}/release/armcal
out=${OUT:-out/demo}
mkdir -p "$out"
M=machines/romer-infinite-2.0.toml
T=examples/truth/romer-paper-errors.toml
step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

step "forward kinematics of examples/data/poses.csv"
"$armcal" fk --machine "$M" --angles examples/data/poses.csv --output "$out/poses-fk.csv"
"$armcal" fk --machine "$M" --angles examples/data/poses.csv

step "sphere fit of a NIST reference data set (sph16)"
"$armcal" fit sphere --points examples/data/nist-sph16.csv

step "the paper's procedure (first lines; all of it in $out/procedure.md)"
"$armcal" plan --machine "$M" --output "$out/procedure.md" --poses "$out/plan.csv" | head -n 12

step "simulate it on a virtual arm (5 um instrument, 2 arcsec encoders, instrument turned and shifted)"
"$armcal" simulate --machine "$M" --truth "$T" --seed 1 \
  --encoder-noise-arcsec 2 --instrument-noise-mm 0.005 \
  --instrument-pose=1500,200,-100,5,-10,120 --output "$out/cal.csv"

step "calibrate with the paper's formulas, as published"
"$armcal" calibrate --machine "$M" --data "$out/cal.csv" --method paper --truth "$T" \
  --output "$out/paper.json"

step "calibrate with the exact model (points weighted by the noise model)"
"$armcal" calibrate --machine "$M" --data "$out/cal.csv" --method model --truth "$T" \
  --instrument-noise-mm 0.005 --encoder-noise-arcsec 2 \
  --output "$out/model.json" --write-machine "$out/corrected.toml"

step "probe the 15.8754 mm standard sphere at 4 points with the virtual arm"
"$armcal" simulate-sphere --truth "$T" --seed 1 --encoder-noise-arcsec 2 --output "$out/sphere.csv"

step "verify: nominal model vs the model method's correction"
"$armcal" verify --machine "$M" --calibration "$out/model.json" --points "$out/sphere.csv"

step "verify: nominal model vs the paper method's correction"
"$armcal" verify --machine "$M" --calibration "$out/paper.json" --points "$out/sphere.csv"

step "the same with 25 points: redundancy gives form error and uncertainty (4 points have none)"
"$armcal" simulate-sphere --truth "$T" --seed 1 --encoder-noise-arcsec 2 --points 25 \
  --output "$out/sphere25.csv"
"$armcal" verify --machine "$M" --calibration "$out/model.json" --points "$out/sphere25.csv"
"$armcal" verify --machine "$M" --calibration "$out/paper.json" --points "$out/sphere25.csv"

step "the paper's CMM (900 x 1500 x 800 mm): the plan fitted into it, and what that costs"
"$armcal" plan --machine "$M" --instrument-volume-mm 900,1500,800 --monte-carlo-seeds 50 \
  --output "$out/procedure-cmm.md" --poses "$out/plan-cmm.csv" | sed -n '/What the volume costs/,$p'

step "simulate the fitted plan in the CMM's frame and calibrate with the exact model"
"$armcal" simulate --machine "$M" --truth "$T" --seed 1 --instrument-volume-mm 900,1500,800 \
  --encoder-noise-arcsec 2 --instrument-noise-mm 0.005 --output "$out/cal-cmm.csv"
"$armcal" calibrate --machine "$M" --data "$out/cal-cmm.csv" --method model --truth "$T" \
  --instrument-noise-mm 0.005 --encoder-noise-arcsec 2 --output "$out/model-cmm.json"

step "what the paper's Eq. 5 and 6 respond to (derived on the virtual arm)"
"$armcal" paper-check --sensitivities | sed -n '/What the paper/,$p'

step "full identification of a 7-axis arm: simulate nests, a sphere and ball bars (5 um, 2 arcsec)"
A7=examples/artefacts/arm7-nests.toml
"$armcal" simulate-artefacts --truth examples/truth/arm7-errors.toml \
  --artefacts examples/artefacts/arm7-nests-truth.toml --postures 30 --seed 1 \
  --encoder-noise-arcsec 2 --instrument-noise-mm 0.005 --output "$out/arm7-artefacts.csv"

step "identify every parameter, with covariance and a 200-trial Monte Carlo"
"$armcal" identify --machine machines/arm7-2.5m.toml --data "$out/arm7-artefacts.csv" \
  --artefacts "$A7" --instrument-noise-mm 0.005 --encoder-noise-arcsec 2 --monte-carlo 200 \
  --output "$out/arm7-identify.json" --write-machine "$out/arm7-identified.toml"

printf 'p_size_mm = 0.02\np_form_mm = 0.04\nl_dia_mm = 0.03\ne_uni_mm = 0.05\nspat_max_mm = 0.03\nspat_2sigma_mm = 0.04\nspat_per_coordinate_mm = 0.03\nspat_2sigma_per_coordinate_mm = 0.03\neffective_diameter_mm = 0.02\nvolumetric_max_mm = 0.05\nvolumetric_2sigma_mm = 0.05\n' \
  > "$out/arm7-spec.toml"
# the certificate's fields (a demonstration: simulated data, said on the report)
printf '\n[certificate]\nlaboratory = "armcal demonstration lab"\ncertificate_number = "DEMO-0001"\ncustomer = "(demonstration)"\narm_model = "7-axis arm CMM, 2.5 m class (virtual)"\narm_serial = "SIM-7"\nprobe = "6 mm ball, 150 mm"\noperator = "examples/demo.sh"\ndate = "(simulated)"\nplace = "virtual"\ntemperature_c = "20.0 (simulated)"\nartefacts = "sphere_25 (25 mm), bars 600 mm and 500 mm, u = 1 um (simulated)"\napproved_by = "(not approved: demonstration)"\nsimulated = true\n\n[uncertainty]\nprobing_mm = 0.002\nencoder_arcsec = 1\n' \
  >> "$out/arm7-spec.toml"
# armcal test exits 3 when a figure fails its limit, 4 when one is not decidable: expected here
# for the nominal model
verdict() { "$@" || { rc=$?; [ "$rc" -eq 3 ] || [ "$rc" -eq 4 ] || exit "$rc"; echo "(exit code $rc: a figure fails or is not decidable; the figures are written)"; }; }
for suite in iso10360-12 b89.4.22; do
  step "$suite: the operator's procedure (all of it in $out/arm7-$suite-procedure.md)"
  "$armcal" plan-test "$suite" --machine machines/arm7-2.5m.toml --artefacts "$A7" \
    --output "$out/arm7-$suite-procedure.md" --poses "$out/arm7-$suite-poses.csv"
  grep -m 3 '^## Step' "$out/arm7-$suite-procedure.md"
  step "$suite tests on the virtual 7-axis arm, placed as the procedure says: nominal model, then the identified one"
  "$armcal" simulate-test "$suite" --truth examples/truth/arm7-errors.toml --artefacts "$A7" \
    --machine machines/arm7-2.5m.toml --seed 2 --encoder-noise-arcsec 1 --instrument-noise-mm 0.002 --output "$out/arm7-$suite.csv"
  verdict "$armcal" test "$suite" --machine machines/arm7-2.5m.toml --log "$out/arm7-$suite.csv" \
    --artefacts "$A7" --spec "$out/arm7-spec.toml" --json "$out/arm7-$suite-nominal.json"
  verdict "$armcal" test "$suite" --machine "$out/arm7-identified.toml" --log "$out/arm7-$suite.csv" \
    --artefacts "$A7" --spec "$out/arm7-spec.toml" --json "$out/arm7-$suite-identified.json"
done

step "the report: identification and the standards' figures before and after (HTML, inline SVG)"
"$armcal" report --result "$out/arm7-identify.json" \
  --test "$out/arm7-iso10360-12-nominal.json" --test "$out/arm7-iso10360-12-identified.json" \
  --test "$out/arm7-b89.4.22-nominal.json" --test "$out/arm7-b89.4.22-identified.json" \
  --data "$out/arm7-artefacts.csv" --output "$out/report.html"
echo "render it to a PNG with: scripts/render-report.sh $out/report.html"

MUKCA=../shared/realdata/mukca
if [ -f "$MUKCA/urdf/panda.urdf" ]; then
  step "real data: a Franka Panda (MUKCa), its URDF imported, identified from two sockets 50 mm apart"
  "$armcal" import urdf "$MUKCA/urdf/panda.urdf" --base panda_link0 --tip ball_link \
    --output "$out/panda.toml" | head -n 1
  # the recordings are headerless radians: one identification file, angles in degrees
  {
    echo "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,theta7_deg"
    for k in 0 1; do
      awk -F, -v t="hole_$k" 'NF == 7 { printf "nest,%s", t;
        for (i = 1; i <= 7; i++) printf ",%.15g", $i * 57.29577951308232; print "" }' \
        "$MUKCA/data/panda_7/front/hole_$k.csv"
    done
  } > "$out/panda-front.csv"
  printf '[[nest]]\nname = "hole_0"\n[[nest]]\nname = "hole_1"\n[[length]]\nbetween = ["hole_0", "hole_1"]\nlength_mm = 50.0\nstd_mm = 0.05\n' \
    > "$out/panda-sockets.toml"
  "$armcal" identify --machine "$out/panda.toml" --data "$out/panda-front.csv" \
    --artefacts "$out/panda-sockets.toml" --output "$out/panda-identify.json" \
    --write-machine "$out/panda-identified.toml"
else
  step "real data: skipped"
  echo "skipped: $MUKCA is not there (the MUKCa recordings of a real Franka Panda, outside this"
  echo "repository; see the README, \"Real data\", for what they are and where they come from)"
fi

printf '\nall outputs in %s\n' "$out"
