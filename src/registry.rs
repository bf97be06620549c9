//! The models a program knows and the problem definitions of each: a value
//! built by code, not a closed list. [`Registry::builtin`] is the five
//! models of this repository; a crate of a user's own adds its generated
//! models to it, with problem definitions of its own ([`Family`]) or with
//! a built-in family that fits (`with_model_like(&MY_MODEL, "cube2d")`: the
//! cube's problems and balance task work for any polygon with a wheel
//! whose contacts are named A, B, ...).
//!
//! Every command and run looks models and problems up in the *current*
//! registry ([`Registry::current`]): the built-in one unless a program
//! [`install`](Registry::install)s its own, as [`crate::cli::main`] does
//! with the registry it is given.
//!
//! ```
//! use inertia_cube::registry::Registry;
//!
//! let r = Registry::builtin();
//! let cube = r.model("cube2d").unwrap();
//! assert!(r.problem(cube, "swing-up").is_ok());
//! // The braked cube's twin under another name, with the cube's problems.
//! let twin = Registry::empty().with_model_like(inertia_cube::models::ALL[0], "cube2d");
//! assert!(twin.is_err(), "an empty registry has no cube2d to be like");
//! ```

use std::sync::{Arc, OnceLock, RwLock};

use cube_runtime::trajopt::Problem;
use cube_runtime::ModelInfo;

use cube_runtime::control::task::LookupError;

use crate::problems::{self, Balancing};

pub use cube_runtime::control::task::Family;

/// A model and its problem definitions (none: its functions, checks and
/// simulator still work).
#[derive(Clone, Copy, Debug)]
struct Entry {
    model: &'static ModelInfo,
    family: Option<Family>,
}

/// Models by name, each with its problem definitions.
#[derive(Clone, Debug)]
pub struct Registry {
    entries: Vec<Entry>,
    default_model: &'static str,
    /// Problems that need what the default model lacks, and the model
    /// they are solved on when none is named.
    default_models: Vec<(&'static str, &'static str)>,
}

static CURRENT: RwLock<Option<Arc<Registry>>> = RwLock::new(None);

/// What makes the current registry when none was installed: for a library
/// whose callers never reach a Rust `main` (a C API).
static PROVIDER: OnceLock<fn() -> Registry> = OnceLock::new();

impl Registry {
    /// No models.
    pub fn empty() -> Self {
        Registry { entries: vec![], default_model: "", default_models: vec![] }
    }

    /// The models generated in this repository with their problem
    /// definitions: `cube2d` (the default), its edits `cube2d_offset`,
    /// `cube2d_rect` and `cube2d_brake` (which the jump-up defaults to),
    /// and `hopper2d`.
    pub fn builtin() -> Self {
        let mut r = Registry::empty();
        for &model in crate::models::ALL.iter() {
            let family = match model.name {
                "cube2d" | "cube2d_offset" | "cube2d_rect" | "cube2d_brake" => Some(problems::cube::FAMILY),
                "hopper2d" => Some(problems::hopper::FAMILY),
                _ => None,
            };
            r = r.with_model(model, family);
        }
        r.with_default_model(crate::models::DEFAULT).with_default_model_for("jump-up", "cube2d_brake")
    }

    /// Add `model` (or replace the one of its name) with `family`. The
    /// first model added is the default until [`with_default_model`]
    /// says otherwise.
    ///
    /// [`with_default_model`]: Registry::with_default_model
    pub fn with_model(mut self, model: &'static ModelInfo, family: Option<Family>) -> Self {
        match self.entries.iter_mut().find(|e| e.model.name == model.name) {
            Some(e) => *e = Entry { model, family },
            None => self.entries.push(Entry { model, family }),
        }
        if self.default_model.is_empty() {
            self.default_model = model.name;
        }
        self
    }

    /// Add `model` with the problem definitions of the registered model
    /// `like` (its family's problems apply where the model can pose them:
    /// [`Problem::poses`]).
    pub fn with_model_like(self, model: &'static ModelInfo, like: &str) -> Result<Self, LookupError> {
        let family = self.family_of(like).ok_or_else(|| match self.model(like) {
            Ok(_) => LookupError::NothingToShare { like: like.to_string(), model: model.name },
            Err(e) => e,
        })?;
        Ok(self.with_model(model, Some(family)))
    }

    /// The model every command uses unless told otherwise.
    pub fn with_default_model(mut self, name: &'static str) -> Self {
        self.default_model = name;
        self
    }

    /// The model `problem` is solved on when the settings name none.
    pub fn with_default_model_for(mut self, problem: &'static str, model: &'static str) -> Self {
        self.default_models.retain(|(p, _)| *p != problem);
        self.default_models.push((problem, model));
        self
    }

    /// Make this the process's current registry (every later look-up by
    /// name uses it).
    pub fn install(self) {
        *CURRENT.write().unwrap_or_else(|e| e.into_inner()) = Some(Arc::new(self));
    }

    /// Let `make` build the current registry the first time one is needed,
    /// unless a program [`install`](Registry::install)s one first. It only
    /// stores the function (no allocation, nothing that can fail), so it
    /// may run before `main`, as the C API's `c_api_over!` does when its
    /// library is loaded. False if a provider was set already (the first
    /// one stays).
    pub fn provide(make: fn() -> Registry) -> bool {
        PROVIDER.set(make).is_ok()
    }

    /// The installed registry, else the provided one, else the built-in one.
    pub fn current() -> Arc<Registry> {
        if let Some(r) = CURRENT.read().unwrap_or_else(|e| e.into_inner()).as_ref() {
            return r.clone();
        }
        let mut slot = CURRENT.write().unwrap_or_else(|e| e.into_inner());
        slot.get_or_insert_with(|| Arc::new(PROVIDER.get().map_or_else(Registry::builtin, |make| make()))).clone()
    }

    /// Every model, in the order added.
    pub fn models(&self) -> Vec<&'static ModelInfo> {
        self.entries.iter().map(|e| e.model).collect()
    }

    /// A model by name; the error lists the registered ones.
    pub fn model(&self, name: &str) -> Result<&'static ModelInfo, LookupError> {
        self.entries.iter().find(|e| e.model.name == name).map(|e| e.model).ok_or_else(|| LookupError::UnknownModel {
            name: name.to_string(),
            registered: self.entries.iter().map(|e| e.model.name).collect(),
        })
    }

    fn family_of(&self, name: &str) -> Option<Family> {
        self.entries.iter().find(|e| e.model.name == name).and_then(|e| e.family)
    }

    /// The problem definitions of `model`, if any.
    pub fn family(&self, model: &ModelInfo) -> Option<Family> {
        self.family_of(model.name)
    }

    /// The default model's name.
    pub fn default_model(&self) -> &'static str {
        self.default_model
    }

    /// The model `problem` is solved on when the settings name none.
    pub fn default_model_for(&self, problem: &str) -> &'static str {
        self.default_models.iter().find(|(p, m)| *p == problem && self.model(m).is_ok()).map_or(self.default_model, |(_, m)| m)
    }

    /// The trajectory-optimization problems of `model` that it can pose.
    pub fn problems(&self, model: &ModelInfo) -> Vec<&'static dyn Problem> {
        self.family(model).map_or(vec![], |f| f.problems_of(model))
    }

    /// A problem of `model` by name; the error lists what the model has,
    /// or says why its family's problem of that name does not apply.
    pub fn problem(&self, model: &ModelInfo, name: &str) -> Result<&'static dyn Problem, LookupError> {
        match self.family(model) {
            Some(f) => f.problem(model, name),
            None => Err(LookupError::no_such_problem(model, name, &[])),
        }
    }

    /// What the commands can do with `model`, for the message of one it
    /// cannot: `trajopt hop, mpc balance` for the hopper.
    pub fn offers(&self, model: &ModelInfo) -> String {
        Family::offers(self.family(model).as_ref(), model)
    }

    /// The balance task of `model`, if its problem definitions have one.
    pub fn balancing(&self, model: &ModelInfo) -> Result<&'static dyn Balancing, LookupError> {
        self.family(model).and_then(|f| f.balance).ok_or(LookupError::NoBalanceTask { model: model.name })
    }
}
