//! Helpers shared by the integration tests of `flyover-volume`.

pub(crate) mod dicom;
