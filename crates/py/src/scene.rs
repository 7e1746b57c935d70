//! Which scene a `Sim` or `SimBatch` simulates: the bundled object scenes, an object file, and
//! what pickling rebuilds a scene from; the simulation settings a control rate gives.

use std::path::PathBuf;
use std::sync::OnceLock;

use pyo3::prelude::*;
use tg_sim::{ObjectSpec, SimConfig};

use crate::errors::{input_error, sim_error};

/// The bundled object scenes (`tg_sim`'s), by name.
pub(crate) fn bundled_objects() -> &'static [(&'static str, ObjectSpec)] {
    static OBJECTS: OnceLock<Vec<(&'static str, ObjectSpec)>> = OnceLock::new();
    OBJECTS.get_or_init(|| {
        ObjectSpec::bundled_names()
            .filter_map(|name| ObjectSpec::bundled(name).ok().map(|spec| (name, spec)))
            .collect()
    })
}

/// Where a scene came from: what pickling rebuilds it from (a file need not exist any more).
#[derive(Clone, Debug)]
pub(crate) enum SceneSource {
    /// A bundled scene, by name.
    Bundled(String),
    /// An object TOML file's text and the name it was read under (for errors).
    Toml { text: String, source: String },
}

impl SceneSource {
    pub(crate) fn parse(&self) -> PyResult<ObjectSpec> {
        match self {
            SceneSource::Bundled(name) => bundled_objects()
                .iter()
                .find(|(stem, _)| *stem == name)
                .map(|(_, spec)| spec.clone())
                .ok_or_else(|| input_error(format!("unknown bundled object '{name}'"))),
            SceneSource::Toml { text, source } => {
                ObjectSpec::from_toml_str(text, source).map_err(sim_error)
            }
        }
    }

    /// The pickled form: `(name, None, None)` or `(None, text, source)`.
    pub(crate) fn state(&self) -> (Option<&str>, Option<&str>, Option<&str>) {
        match self {
            SceneSource::Bundled(name) => (Some(name), None, None),
            SceneSource::Toml { text, source } => (None, Some(text), Some(source)),
        }
    }

    pub(crate) fn from_state(
        name: Option<String>,
        text: Option<String>,
        source: Option<String>,
    ) -> PyResult<Option<Self>> {
        Ok(match (name, text) {
            (Some(name), None) => Some(SceneSource::Bundled(name)),
            (None, Some(text)) => Some(SceneSource::Toml {
                text,
                source: source.unwrap_or_else(|| "<pickle>".into()),
            }),
            (None, None) => None,
            (Some(_), Some(_)) => {
                return Err(input_error(
                    "a pickled scene has a bundled name or a TOML text, not both",
                ))
            }
        })
    }
}

/// The pickled form of an optional scene: `(None, None, None)` for free space.
pub(crate) fn pickled_scene(
    scene: Option<&SceneSource>,
) -> (Option<&str>, Option<&str>, Option<&str>) {
    scene.map(SceneSource::state).unwrap_or_default()
}

/// The inverse of [`pickled_scene`]: the scene rebuilt and parsed again, `None` for free space.
pub(crate) fn unpickled_scene(
    name: Option<String>,
    text: Option<String>,
    source: Option<String>,
) -> PyResult<Option<(ObjectSpec, SceneSource)>> {
    match SceneSource::from_state(name, text, source)? {
        Some(s) => Ok(Some((s.parse()?, s))),
        None => Ok(None),
    }
}

/// Resolves the `object` argument: a bundled scene's name, or a path to an object TOML file.
pub(crate) fn resolve_object(obj: &Bound<'_, PyAny>) -> PyResult<(ObjectSpec, SceneSource)> {
    if let Ok(name) = obj.extract::<String>() {
        if let Some((stem, spec)) = bundled_objects().iter().find(|(stem, _)| *stem == name) {
            return Ok((spec.clone(), SceneSource::Bundled((*stem).to_owned())));
        }
        if !(name.ends_with(".toml") || name.contains(std::path::MAIN_SEPARATOR)) {
            let names: Vec<&str> = bundled_objects().iter().map(|(s, _)| *s).collect();
            return Err(input_error(format!(
                "unknown object '{name}' (bundled: {}; or give the path of an object TOML file)",
                names.join(", ")
            )));
        }
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        crate::errors::InputTypeError::new_err(
            "argument 'object' must be a bundled object's name, a file path or None",
        )
    })?;
    let source = path.display().to_string();
    let text = tg_sim::read_scene_file(&path).map_err(sim_error)?;
    let spec = ObjectSpec::from_toml_str(&text, &source).map_err(sim_error)?;
    Ok((spec, SceneSource::Toml { text, source }))
}

/// The optional `object` argument of `Sim` and `SimBatch`.
pub(crate) fn resolve_scene(
    object: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<(ObjectSpec, SceneSource)>> {
    object
        .filter(|o| !o.is_none())
        .map(resolve_object)
        .transpose()
}

pub(crate) fn config_for(control_rate_hz: u32) -> PyResult<SimConfig> {
    let config = SimConfig {
        control_rate_hz,
        ..SimConfig::default()
    };
    config.substeps().map_err(sim_error)?;
    Ok(config)
}
