//! Model-file surgery shared by the test binaries: a file taken apart into its tensors and
//! metadata, edited, and written back, to make the damaged files the loader must refuse.
// Each test binary compiles its own copy and uses only part of it.
#![allow(dead_code)]

use std::collections::HashMap;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

/// One tensor of a file: name, dtype, shape and its bytes.
pub type Tensor = (String, Dtype, Vec<usize>, Vec<u8>);

/// A model file's tensors (sorted by name) and metadata, to edit and write back.
pub struct Parts {
    pub tensors: Vec<Tensor>,
    pub meta: HashMap<String, String>,
}

/// `bytes` taken apart; panics unless they are a safetensors file with metadata (as every
/// model file is).
pub fn parts(bytes: &[u8]) -> Parts {
    let (_, header) = SafeTensors::read_metadata(bytes).unwrap();
    let st = SafeTensors::deserialize(bytes).unwrap();
    let mut tensors: Vec<_> = st
        .tensors()
        .into_iter()
        .map(|(n, v)| (n, v.dtype(), v.shape().to_vec(), v.data().to_vec()))
        .collect();
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    Parts {
        tensors,
        meta: header.metadata().clone().unwrap(),
    }
}

/// `tensors` and `meta` written back as a safetensors file.
pub fn rebuild(tensors: &[Tensor], meta: &HashMap<String, String>) -> Vec<u8> {
    let views: Vec<_> = tensors
        .iter()
        .map(|(n, d, s, b)| (n.clone(), TensorView::new(*d, s.clone(), b).unwrap()))
        .collect();
    safetensors::serialize(views, Some(meta.clone())).unwrap()
}

impl Parts {
    /// The edited file.
    pub fn bytes(&self) -> Vec<u8> {
        rebuild(&self.tensors, &self.meta)
    }

    /// The tensor `name`, to edit; panics when there is none.
    pub fn tensor(&mut self, name: &str) -> &mut Tensor {
        self.tensors.iter_mut().find(|t| t.0 == name).unwrap()
    }
}
