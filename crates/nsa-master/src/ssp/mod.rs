//! SSP (System Structure and Parameterization, schemas in `tests/schemas/ssp/`): reading an
//! `.ssp` into a [`SystemSpec`](crate::system::SystemSpec) ([`read`], which
//! [`crate::load`](mod@crate::load) calls) and exporting a `SystemSpec` as one ([`write`](mod@write)); [`common`] holds
//! the vocabulary both share.
//!
//! Export writes an `.ssp` zip with `SystemStructure.ssd` (SSD version 1.0, valid against
//! `SystemStructureDescription.xsd` and FMPy's SSD reader) and the FMUs under `resources/`.
//! Each instance is an `ssd:Component` with one `ssd:Connector` per input, output and parameter
//! of its FMU, typed with every FMI 2.0 type: `ssc:Real` (with the variable's `unit`, or its
//! declared type's, when the FMU defines that unit with a `BaseUnit`; the root's `ssd:Units`
//! then holds the `ssc:Unit`), `ssc:Integer`, `ssc:Boolean`, `ssc:String` and
//! `ssc:Enumeration name="..."` naming the variable's declared type, whose items go into the
//! root's `ssd:Enumerations`. A unit without a `BaseUnit` (FMI 2.0 section 2.2.2 allows it,
//! SSP's `ssc:Unit` requires one) is left off the connector; SSP then takes the unit of the
//! FMU variable. Start values are an inline `ssv:ParameterSet` in the component's
//! `ssd:ParameterBindings`; connections are `ssd:Connection`s; start and stop go into
//! `ssd:DefaultExperiment`, and the settings SSP has no element for (step, algorithm, output
//! interval, recorded variables, tolerances) into an `ssc:Annotation` of type
//! `org.nsa-cosim.simulation` there, which other tools ignore.
//!
//! **OMSimulator.** Its `oms_importFile` takes the system type and the step from its own
//! annotation only and wants identifier names, so the export also writes, on the `ssd:System`,
//! an `ssc:Annotation` of type `org.openmodelica` with `oms:FixedStepMaster` (`oms-ma`,
//! `stepSize`, tolerances; `oms:VariableStepMaster` `oms-mav` for `adaptive`), and it writes
//! the model, system and component names as identifiers `[A-Za-z_][A-Za-z0-9_]*` (see
//! [`identifier`]: `single-joint-tsm` becomes `single_joint_tsm`), renaming the instances
//! consistently in connections, parameter sets and recorded variables. Two instances whose
//! names become the same identifier are an error. FMU variable names are kept as they are.
//!
//! A system with `sources` (time-varying inputs) is **not exported**: SSD 1.0 has no element
//! for a signal generator (an `ssv` parameter is a constant), and an annotation other tools
//! ignore would silently run a different experiment there. [`system_structure`] fails with an
//! error naming the first source; remove the sources (or model them as an FMU) to export.
//!
//! Import reads the same structure (any SSD with FMU components, inline parameter sets and
//! connections; nested systems and parameter mappings are not supported and are reported),
//! including SSDs other tools write. The simulation settings come from, in this order of
//! precedence (see [`parse_ssd_with`]):
//!
//! 1. the caller's [`Overrides`](crate::system::Overrides) (the CLI's `--step` / `--stop`);
//! 2. our `org.nsa-cosim.simulation` annotation (step, algorithm, ...);
//! 3. OMSimulator's `org.openmodelica` annotation on the system
//!    (`oms:SimulationInformation/oms:FixedStepMaster/@stepSize`);
//! 4. `ssd:DefaultExperiment` (`startTime`, default 0, and `stopTime`).
//!
//! A step or stop time none of them gives is an error naming the file, what is missing and
//! how to pass it. The archive is unpacked into a temporary directory that lives as long as
//! the returned spec.

pub mod common;
pub mod read;
pub mod write;

pub use read::{import_ssp, import_ssp_with, parse_ssd, parse_ssd_with};
pub use write::{export_ssp, identifier, system_structure};
