//! Capturing a light probe from photographs (`relight assemble`): bracketed exposures of one
//! view, read as the camera stored them ([`frames`]), optionally aligned ([`align`]), the
//! camera's response recovered from them ([`response`]: Debevec & Malik 1997, or Robertson
//! et al. 1999), merged into one radiance map ([`merge`]), and a photographed mirror ball
//! found and cropped to a mirror-ball map, or two views of it merged ([`ball`]).

pub mod align;
pub mod ball;
pub mod frames;
pub mod merge;
pub mod plot;
pub mod response;
pub mod synthetic;
