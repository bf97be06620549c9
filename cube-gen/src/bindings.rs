//! Manifest -> Rust tokens.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::manifest::{Function, Io, Manifest};

pub(crate) fn camel_case(s: &str) -> String {
    s.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            match c.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + c.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

/// Manifest text as rustdoc text: brackets such as `[kg]` are not links.
fn doc_text(s: &str) -> String {
    s.replace('[', "\\[").replace(']', "\\]")
}

fn ident(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

fn f64_lit(x: f64) -> TokenStream {
    if x.is_infinite() {
        if x > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        }
    } else {
        let lit = Literal::f64_unsuffixed(x);
        quote!(#lit)
    }
}

fn usize_lits(v: &[usize]) -> Vec<Literal> {
    v.iter().map(|&k| Literal::usize_unsuffixed(k)).collect()
}

fn str_array(names: &[String]) -> TokenStream {
    quote!([#(#names),*])
}

fn sparsity_tokens(rt: &TokenStream, io: &Io) -> TokenStream {
    let (nrow, ncol) = (Literal::usize_unsuffixed(io.nrow), Literal::usize_unsuffixed(io.ncol));
    let colind = usize_lits(&io.colind);
    let row = usize_lits(&io.row);
    quote! {
        #rt::Sparsity { nrow: #nrow, ncol: #ncol, colind: &[#(#colind),*], row: &[#(#row),*] }
    }
}

fn function_module(rt: &TokenStream, f: &Function) -> TokenStream {
    let module = ident(&f.role);
    let struct_name = format_ident!("{}", camel_case(&f.role));
    let sym = |suffix: &str| format_ident!("{}{}", f.name, suffix);
    let (eval, work, n_in, n_out, sp_in, sp_out) =
        (sym(""), sym("_work"), sym("_n_in"), sym("_n_out"), sym("_sparsity_in"), sym("_sparsity_out"));
    let name = &f.name;
    let role = &f.role;
    let doc = &f.doc;
    let doc_rendered = doc_text(&f.doc);
    let wrt: Vec<&String> = f.wrt.iter().flatten().collect();
    let of = f.of.clone().unwrap_or_default();
    let kind = match f.kind.as_str() {
        "jacobian" => quote!(#rt::FunctionKind::Jacobian { of: #of, wrt: &[#(#wrt),*] }),
        "hessian" => quote!(#rt::FunctionKind::Hessian { of: #of, wrt: &[#(#wrt),*] }),
        _ => quote!(#rt::FunctionKind::Value),
    };

    let len_consts: Vec<TokenStream> = f
        .inputs
        .iter()
        .map(|io| {
            let c = format_ident!("{}_LEN", io.name.to_ascii_uppercase());
            let n = Literal::usize_unsuffixed(io.nnz());
            let d = format!("Number of values of input `{}` ({}x{}).", io.name, io.nrow, io.ncol);
            quote!(#[doc = #d] pub const #c: usize = #n;)
        })
        .collect();
    let out = &f.outputs[0];
    let out_nnz = Literal::usize_unsuffixed(out.nnz());
    let out_sparsity = sparsity_tokens(rt, out);
    let out_doc = format!(
        "Pattern of output `{}` ({}x{}, {} nonzeros, column-major).",
        out.name,
        out.nrow,
        out.ncol,
        out.nnz()
    );

    let io_spec = |io: &Io| {
        let n = &io.name;
        let sp = sparsity_tokens(rt, io);
        quote!(#rt::IoSpec { name: #n, sparsity: #sp })
    };
    let inputs: Vec<TokenStream> = f.inputs.iter().map(io_spec).collect();
    let outputs: Vec<TokenStream> = f.outputs.iter().map(io_spec).collect();
    let w = &f.work;
    let (sz_arg, sz_res, sz_iw, sz_w) = (
        Literal::usize_unsuffixed(w.sz_arg),
        Literal::usize_unsuffixed(w.sz_res),
        Literal::usize_unsuffixed(w.sz_iw),
        Literal::usize_unsuffixed(w.sz_w),
    );

    let arg_names: Vec<Ident> = f.inputs.iter().map(|io| ident(&io.name)).collect();
    let arg_lens: Vec<Literal> = f.inputs.iter().map(|io| Literal::usize_unsuffixed(io.nnz())).collect();
    let out_name = ident(&out.name);
    let struct_doc = format!("Evaluator of `{name}` with its own work buffers (not shared between threads).");

    quote! {
        #[doc = #doc_rendered]
        #[allow(non_snake_case)]
        pub mod #module {
            use super::ffi;

            pub const NAME: &str = #name;
            #(#len_consts)*
            /// Number of values of the output.
            pub const OUTPUT_NNZ: usize = #out_nnz;
            #[doc = #out_doc]
            pub const OUTPUT_SPARSITY: #rt::Sparsity = #out_sparsity;

            // SAFETY: the manifest this was generated from describes these
            // entry points of the generated C (work sizes and patterns);
            // `MODEL_INFO.verify()` checks it against the compiled code.
            pub static SPEC: #rt::FunctionSpec = unsafe {
                #rt::FunctionSpec::new(
                    #name,
                    #role,
                    #doc,
                    #kind,
                    &[#(#inputs),*],
                    &[#(#outputs),*],
                    #rt::WorkSizes { sz_arg: #sz_arg, sz_res: #sz_res, sz_iw: #sz_iw, sz_w: #sz_w },
                    #rt::CEntryPoints {
                        eval: ffi::#eval,
                        work: ffi::#work,
                        n_in: ffi::#n_in,
                        n_out: ffi::#n_out,
                        sparsity_in: ffi::#sp_in,
                        sparsity_out: ffi::#sp_out,
                    },
                )
            };

            #[doc = #struct_doc]
            pub struct #struct_name(#rt::Evaluator);

            impl #struct_name {
                pub fn new() -> Self {
                    #struct_name(#rt::Evaluator::new(&SPEC))
                }

                /// Evaluate; the output holds the nonzeros of [`OUTPUT_SPARSITY`].
                pub fn eval(&mut self, #(#arg_names: &[f64; #arg_lens],)* #out_name: &mut [f64; #out_nnz]) -> Result<(), #rt::EvalError> {
                    self.0.eval(&[#(#arg_names),*], &mut [#out_name])
                }

                pub fn as_evaluator(&mut self) -> &mut #rt::Evaluator {
                    &mut self.0
                }
            }

            impl Default for #struct_name {
                fn default() -> Self {
                    Self::new()
                }
            }
        }
        pub use #module::#struct_name;
    }
}

fn ffi_block(f: &Function, rt: &TokenStream) -> TokenStream {
    let sym = |suffix: &str| format_ident!("{}{}", f.name, suffix);
    let (eval, work, n_in, n_out, sp_in, sp_out) =
        (sym(""), sym("_work"), sym("_n_in"), sym("_n_out"), sym("_sparsity_in"), sym("_sparsity_out"));
    quote! {
        pub fn #eval(arg: *const *const f64, res: *const *mut f64, iw: *mut #rt::function::CasadiInt, w: *mut f64, mem: ::std::os::raw::c_int) -> ::std::os::raw::c_int;
        pub fn #work(sz_arg: *mut #rt::function::CasadiInt, sz_res: *mut #rt::function::CasadiInt, sz_iw: *mut #rt::function::CasadiInt, sz_w: *mut #rt::function::CasadiInt) -> ::std::os::raw::c_int;
        pub fn #n_in() -> #rt::function::CasadiInt;
        pub fn #n_out() -> #rt::function::CasadiInt;
        pub fn #sp_in(i: #rt::function::CasadiInt) -> *const #rt::function::CasadiInt;
        pub fn #sp_out(i: #rt::function::CasadiInt) -> *const #rt::function::CasadiInt;
    }
}

pub(crate) fn generate(m: &Manifest, runtime_path: &str) -> Result<TokenStream, String> {
    let rt: TokenStream = runtime_path.parse().map_err(|e| format!("runtime path {runtime_path:?}: {e}"))?;
    let model_struct = format_ident!("{}", camel_case(&m.model));
    let d = &m.dimensions;
    let [nq, nx, nu, nc, nf, ns] =
        [d.nq, d.nx, d.nu, d.n_contacts, d.n_forces, d.n_slacks].map(Literal::usize_unsuffixed);
    let n_params = Literal::usize_unsuffixed(m.params.len());
    let (model_name, casadi_version, source_hash) = (&m.model, &m.casadi_version, &m.source_hash);
    let coordinate_names = str_array(&m.names.q);
    let angles = m
        .names
        .angles
        .iter()
        .map(|a| {
            m.names.q.iter().position(|q| q == a).map(Literal::usize_unsuffixed).ok_or_else(|| {
                format!("manifest of {}: angle {a:?} is not a coordinate (names.q: {})", m.model, m.names.q.join(", "))
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    let state_names = str_array(&m.names.x);
    let input_names = str_array(&m.names.u);
    let contact_names = str_array(&m.names.contacts);
    let force_names = str_array(&m.names.forces);
    let slack_names = str_array(&m.names.slacks);
    let friction_param = m
        .params
        .iter()
        .position(|p| p.name == m.friction_param)
        .map(Literal::usize_unsuffixed)
        .ok_or("friction_param names no parameter")?;
    let model_file = &m.model_file;
    let shapes: Vec<TokenStream> = m
        .drawing
        .iter()
        .map(|s| {
            let name = &s.name;
            let kind = match s.kind.as_str() {
                "polygon" => quote!(#rt::ShapeKind::Polygon),
                "line" => quote!(#rt::ShapeKind::Line),
                _ => quote!(#rt::ShapeKind::Circle),
            };
            let (points, offset) = (Literal::usize_unsuffixed(s.points), Literal::usize_unsuffixed(s.offset));
            quote!(#rt::Shape { name: #name, kind: #kind, points: #points, offset: #offset })
        })
        .collect();

    let brakes: Vec<TokenStream> = m
        .brakes
        .iter()
        .map(|b| {
            let input = m.names.u.iter().position(|u| *u == b.input).map(Literal::usize_unsuffixed);
            let capacity = m.params.iter().position(|p| p.name == b.capacity_param).map(Literal::usize_unsuffixed);
            quote!(#rt::Brake { input: #input, capacity_param: #capacity })
        })
        .collect();

    let param_fields: Vec<Ident> = m.params.iter().map(|p| ident(&p.name)).collect();
    let param_names: Vec<&String> = m.params.iter().map(|p| &p.name).collect();
    let param_docs: Vec<String> = m.params.iter().map(|p| doc_text(&format!("{} (default {}).", p.doc, p.default))).collect();
    let param_defaults: Vec<TokenStream> = m.params.iter().map(|p| f64_lit(p.default)).collect();
    let param_specs: Vec<TokenStream> = m
        .params
        .iter()
        .map(|p| {
            let (name, doc) = (&p.name, &p.doc);
            let default = f64_lit(p.default);
            let lower = f64_lit(p.lower.unwrap_or(f64::NEG_INFINITY));
            let incl = p.lower_inclusive;
            let upper = f64_lit(p.upper.unwrap_or(f64::INFINITY));
            quote!(#rt::ParamSpec { name: #name, default: #default, doc: #doc, lower: #lower, lower_inclusive: #incl, upper: #upper })
        })
        .collect();
    let param_indices: Vec<Literal> = (0..m.params.len()).map(Literal::usize_unsuffixed).collect();

    let ffi: Vec<TokenStream> = m.functions.iter().map(|f| ffi_block(f, &rt)).collect();
    let modules: Vec<TokenStream> = m.functions.iter().map(|f| function_module(&rt, f)).collect();
    let spec_refs: Vec<TokenStream> = m
        .functions
        .iter()
        .map(|f| {
            let module = ident(&f.role);
            quote!(&#module::SPEC)
        })
        .collect();
    let n_functions = Literal::usize_unsuffixed(m.functions.len());
    let model_doc = format!(
        "Generated model `{}` (CasADi {}, sources {}).",
        m.model, m.casadi_version, m.source_hash
    );

    Ok(quote! {
        #[doc = #model_doc]
        pub struct #model_struct;

        pub const MODEL_NAME: &str = #model_name;
        pub const CASADI_VERSION: &str = #casadi_version;
        /// Hash of the generator sources this code was generated from.
        pub const SOURCE_HASH: &str = #source_hash;

        /// Generalized coordinates.
        pub const NQ: usize = #nq;
        /// States: coordinates, then velocities.
        pub const NX: usize = #nx;
        pub const NU: usize = #nu;
        pub const N_CONTACTS: usize = #nc;
        /// Contact force components, (tangential, normal) per contact.
        pub const N_FORCES: usize = #nf;
        /// Maximal-dissipation slacks (lp, lm, gamma) per contact.
        pub const N_SLACKS: usize = #ns;
        pub const N_PARAMS: usize = #n_params;

        pub const COORDINATE_NAMES: [&str; NQ] = #coordinate_names;
        pub const STATE_NAMES: [&str; NX] = #state_names;
        pub const INPUT_NAMES: [&str; NU] = #input_names;
        pub const CONTACT_NAMES: [&str; N_CONTACTS] = #contact_names;
        pub const FORCE_NAMES: [&str; N_FORCES] = #force_names;
        pub const SLACK_NAMES: [&str; N_SLACKS] = #slack_names;

        /// Physical parameters, runtime inputs of every generated function.
        #[allow(non_snake_case)]
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Params {
            #(#[doc = #param_docs] pub #param_fields: f64,)*
        }

        impl Default for Params {
            fn default() -> Self {
                Params { #(#param_fields: #param_defaults,)* }
            }
        }

        impl Params {
            pub const NAMES: [&'static str; N_PARAMS] = [#(#param_names),*];

            /// The vector passed as input `p` of the generated functions.
            pub fn to_array(&self) -> [f64; N_PARAMS] {
                [#(self.#param_fields),*]
            }

            /// From a `p` vector, validated.
            pub fn from_slice(values: &[f64]) -> Result<Self, #rt::ParamError> {
                MODEL_INFO.validate_params(values)?;
                Ok(Params { #(#param_fields: values[#param_indices],)* })
            }

            /// Every value finite and inside its physical range.
            pub fn validate(&self) -> Result<(), #rt::ParamError> {
                MODEL_INFO.validate_params(&self.to_array())
            }

            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    #(#param_names => Some(self.#param_fields),)*
                    _ => None,
                }
            }

            /// Set by name; the value is range-checked.
            pub fn set(&mut self, name: &str, value: f64) -> Result<(), #rt::ParamError> {
                let index = MODEL_INFO.param_index(name)?;
                MODEL_INFO.params[index].check(value)?;
                match index {
                    #(#param_indices => self.#param_fields = value,)*
                    _ => unreachable!("param_index returned a known index"),
                }
                Ok(())
            }
        }

        pub static PARAM_SPECS: [#rt::ParamSpec; N_PARAMS] = [#(#param_specs),*];

        #[allow(dead_code)]
        mod ffi {
            extern "C" {
                #(#ffi)*
            }
        }

        #(#modules)*

        pub static FUNCTIONS: [&#rt::FunctionSpec; #n_functions] = [#(#spec_refs),*];

        pub static MODEL_INFO: #rt::ModelInfo = #rt::ModelInfo {
            name: #model_name,
            model_file: #model_file,
            friction_param: #friction_param,
            drawing: &[#(#shapes),*],
            brakes: &[#(#brakes),*],
            casadi_version: #casadi_version,
            source_hash: #source_hash,
            dims: #rt::Dimensions { nq: NQ, nx: NX, nu: NU, n_contacts: N_CONTACTS, n_forces: N_FORCES, n_slacks: N_SLACKS },
            coordinate_names: &COORDINATE_NAMES,
            angles: &[#(#angles),*],
            state_names: &STATE_NAMES,
            input_names: &INPUT_NAMES,
            contact_names: &CONTACT_NAMES,
            force_names: &FORCE_NAMES,
            slack_names: &SLACK_NAMES,
            params: &PARAM_SPECS,
            functions: &FUNCTIONS,
        };

        impl #rt::Model for #model_struct {
            fn info() -> &'static #rt::ModelInfo {
                &MODEL_INFO
            }
        }

        /// Cross-check the compiled C (work sizes, sparsity) against the manifest.
        pub fn verify() -> Result<(), #rt::SpecMismatch> {
            MODEL_INFO.verify()
        }
    })
}
