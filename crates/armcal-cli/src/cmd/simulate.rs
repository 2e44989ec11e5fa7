//! `armcal simulate`: the procedure on a virtual arm.

use crate::args::SimulateArgs;
use armcal::calib::plan::plan;
use armcal::calib::simulate::{simulate, SimOptions};
use armcal_io::{error::write_atomic, machine_toml::read_machine, measurements};

pub fn run(a: SimulateArgs) -> anyhow::Result<()> {
    let nominal = read_machine(&a.machine)?;
    let truth = read_machine(&a.truth)?;
    let p = plan(&nominal, &a.plan.options())?;
    let opts = SimOptions {
        encoder_noise_arcsec: a.encoder_noise_arcsec,
        instrument_noise_mm: a.instrument_noise_mm,
        instrument_pose: a.instrument_pose,
        seed: a.seed,
    };
    let data = simulate(&p, &truth, &opts)?;
    let b = a.instrument_pose;
    let comment = format!(
        "armcal simulate: virtual arm `{}` (truth {}), plan of `{}`\n\
         seed {}, encoder noise {} arcsec, instrument noise {} mm, instrument pose \
         t_mm = [{:.6}, {:.6}, {:.6}] r_deg = [{:.9}, {:.9}, {:.9}]",
        truth.name(),
        a.truth.display(),
        nominal.name(),
        a.seed,
        a.encoder_noise_arcsec,
        a.instrument_noise_mm,
        b.translation_mm[0],
        b.translation_mm[1],
        b.translation_mm[2],
        b.rotation_deg()[0],
        b.rotation_deg()[1],
        b.rotation_deg()[2]
    );
    write_atomic(
        &a.output,
        &measurements::measurements_to_csv(&data, &comment),
    )?;
    println!(
        "armcal simulate: {} points -> {}",
        data.len(),
        a.output.display()
    );
    Ok(())
}
