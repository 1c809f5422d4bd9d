//! The one way a cycle model declares its ports: [`ports!`](crate::ports) turns one list, in the
//! RTL module's declaration order, into a struct of typed [`PortHandle`]s named exactly as the
//! RTL's ports (`rst_ni`, `fg_valid_i`, ...) plus the [`PortMap`] that lays them out. The cycle
//! model, its stimulus (`testbench/src/stim/X.rs`) and any parent model that instantiates it
//! (through [`super::Instance`]) all use this one struct; the harness checks the map against the
//! Verilated header of the RTL module before every run (`testbench/src/verilated.rs`).

/// Declare the ports of one RTL module.
///
/// ```
/// pm_model::ports! {
///     /// Ports of `pm_example`.
///     pub struct ExamplePorts(width: usize) {
///         rst_ni: input(1),
///         valid_i: input(1),
///         ready_o: output(1),
///         data_i: input(width).handshake("valid_i", Some("ready_o")),
///     }
/// }
/// let p = ExamplePorts::new(40);
/// assert_eq!(p.map.ports().len(), 4);
/// assert_eq!(p.data_i.width, 40);
/// ```
///
/// The optional parameter list becomes the arguments of `new`; widths and the builder calls
/// after each direction (`.kind(..)`, `.handshake(..)`) are expressions over them. A module
/// whose port list is partly generated (one port pair per packet of the catalogue) appends the
/// generated ports with `extend(expr)` after the braces (`expr` is a `Vec<Port>` built from the
/// same source that generates the RTL); their handles are looked up by name in `map`.
#[macro_export]
macro_rules! ports {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident $( ( $($arg:ident : $argty:ty),* $(,)? ) )? {
            $(
                $(#[$pmeta:meta])*
                $port:ident : $dir:ident ( $width:expr ) $( . $m:ident ( $($margs:expr),* ) )*
            ),* $(,)?
        } $( extend ( $extra:expr ) )?
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug)]
        $vis struct $name {
            /// The layout of every port in the word buffers (shared: models copy their port
            /// struct in every `eval`/`tick`, and the map holds the ports' names).
            pub map: ::std::sync::Arc<$crate::sim::PortMap>,
            $(
                $(#[$pmeta])*
                pub $port: $crate::sim::PortHandle,
            )*
        }

        impl $name {
            /// The ports, laid out.
            #[allow(clippy::too_many_arguments, clippy::new_without_default)]
            pub fn new($( $($arg: $argty),* )?) -> Self {
                #[allow(unused_mut)]
                let mut ports = vec![
                    $( $crate::sim::Port::$dir(stringify!($port), $width) $( .$m($($margs),*) )* ),*
                ];
                $( ports.extend($extra); )?
                let map = ::std::sync::Arc::new($crate::sim::PortMap::new(ports));
                $name {
                    $( $port: map.handle(stringify!($port)), )*
                    map,
                }
            }

            /// The same handles in `map`, a map of this module's ports built elsewhere (a
            /// stimulus given its model's [`ports`]($crate::sim::CycleModel::ports)). Panics
            /// if `map` lacks one of the ports, as [`PortMap::handle`]($crate::sim::PortMap::handle) does.
            pub fn bind(map: &$crate::sim::PortMap) -> Self {
                let map = ::std::sync::Arc::new(map.clone());
                $name {
                    $( $port: map.handle(stringify!($port)), )*
                    map,
                }
            }
        }
    };
}
