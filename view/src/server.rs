//! The view as a whole: the listening socket, the Zenoh subscription, the encoder thread and
//! the server thread (a current-thread Tokio runtime: one task per client). Dropping the
//! [`View`] stops all of it.

use std::{
    collections::HashMap,
    net::{Ipv4Addr, SocketAddr, SocketAddrV4},
    sync::Arc,
    thread::JoinHandle,
};

use foxglove::websocket::ws_protocol::server::{server_info::Capability, ServerInfo};
use tokio_tungstenite::tungstenite::Message;

use crate::{
    bridge::{self, Inbox},
    hub::Hub,
    throttle::{Gate, Throttle},
    ViewError,
};

/// Where the view listens unless told: this machine only, Foxglove's usual port.
pub const DEFAULT_LISTEN: SocketAddr = SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 8765));

/// What to show and where.
#[derive(Debug, Clone)]
pub struct Options {
    /// The flow's name (`name:` of its file).
    pub flow: String,
    pub listen: SocketAddr,
    pub throttles: Vec<Throttle>,
    /// Offer the e-stop service (`/hitl/estop`): the one thing a client may do to the flow.
    pub allow_estop: bool,
}

/// A running view; dropping it stops it.
pub struct View {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    server: Option<JoinHandle<()>>,
    encoder: Option<JoinHandle<()>>,
    inbox: Arc<Inbox>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl std::fmt::Debug for View {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("View").field("addr", &self.addr).finish()
    }
}

fn server_info(flow: &str, services: bool) -> Message {
    let metadata = HashMap::from([("flow".to_owned(), flow.to_owned())]);
    let mut info = ServerInfo::new(format!("hitl-flow view: {flow}"))
        .with_metadata(metadata)
        .with_session_id(format!("{flow}-{}", std::process::id()));
    if services {
        info = info
            .with_capabilities([Capability::Services])
            .with_supported_encodings(["json"]);
    }
    Message::from(&info)
}

fn start_error(what: &'static str) -> impl Fn(std::io::Error) -> ViewError {
    move |error| ViewError::Start { what, error }
}

impl View {
    /// Listens on `options.listen` and shows `options.flow`, reached through `session`.
    pub fn start(session: &zenoh::Session, options: Options) -> Result<View, ViewError> {
        let listen_error = |error| ViewError::Listen {
            addr: options.listen,
            error,
        };
        let listener = std::net::TcpListener::bind(options.listen).map_err(listen_error)?;
        listener.set_nonblocking(true).map_err(listen_error)?;
        let addr = listener.local_addr().map_err(listen_error)?;
        let estop = options.allow_estop.then(|| crate::estop::Estop {
            session: session.clone(),
            flow: options.flow.clone(),
        });
        let hub = Arc::new(Hub::new(estop));
        let inbox = Arc::new(Inbox::default());
        let encoder = {
            let (inbox, hub) = (Arc::clone(&inbox), Arc::clone(&hub));
            std::thread::Builder::new()
                .name("view-encode".into())
                .spawn(move || bridge::encode_loop(&inbox, &hub))
                .map_err(start_error("encoder thread"))?
        };
        let close = |inbox: &Inbox| inbox.close();
        let subscriber = bridge::subscribe(
            session,
            &options.flow,
            Arc::clone(&inbox),
            Gate::new(&options.throttles),
        )
        .inspect_err(|_| close(&inbox))?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .inspect_err(|_| close(&inbox))
            .map_err(start_error("runtime"))?;
        let (stop, stopped) = tokio::sync::oneshot::channel();
        let info = server_info(&options.flow, options.allow_estop);
        let server = std::thread::Builder::new()
            .name("view-server".into())
            .spawn(move || runtime.block_on(accept(listener, hub, info, stopped)))
            .inspect_err(|_| close(&inbox))
            .map_err(start_error("server thread"))?;
        Ok(View {
            addr,
            stop: Some(stop),
            server: Some(server),
            encoder: Some(encoder),
            inbox,
            _subscriber: subscriber,
        })
    }

    /// The address it listens on (the port chosen when --listen gave port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves until the server thread ends (it does not on its own: for a command that runs
    /// until it is killed).
    pub fn wait(mut self) {
        if let Some(server) = self.server.take() {
            let _ = server.join();
        }
    }
}

impl Drop for View {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        self.inbox.close();
        for thread in [self.server.take(), self.encoder.take()]
            .into_iter()
            .flatten()
        {
            let _ = thread.join();
        }
    }
}

async fn accept(
    listener: std::net::TcpListener,
    hub: Arc<Hub>,
    info: Message,
    mut stopped: tokio::sync::oneshot::Receiver<()>,
) {
    let listener = match tokio::net::TcpListener::from_std(listener) {
        Ok(listener) => listener,
        Err(error) => {
            tracing::error!("the view cannot listen: {error}");
            return;
        }
    };
    loop {
        tokio::select! {
            _ = &mut stopped => return,
            accepted = listener.accept() => match accepted {
                Ok((stream, addr)) => {
                    let _ = stream.set_nodelay(true);
                    tokio::spawn(crate::peer::serve(stream, addr, Arc::clone(&hub), info.clone()));
                }
                Err(error) => tracing::warn!("the view cannot accept a client: {error}"),
            },
        }
    }
}
