//! A Rerun store built directly as chunks and log messages.
//!
//! `RecordingStream` batches rows on background threads and hands them to a
//! sink; for a file written in one go that is pure overhead (and, on a loaded
//! machine, the thread hand-offs cost more than the data). Here every call
//! makes exactly one chunk, in call order, on the calling thread.

use rerun::external::re_log_types::{
    BlueprintActivationCommand, SetStoreInfo, StoreInfo, StoreSource,
};
use rerun::log::{Chunk, ChunkComponents, ChunkId, LogMsg, RowId, TimeColumn};
use rerun::time::TimePoint;
use rerun::{AsComponents, EntityPath, SerializedComponentColumn, StoreId, StoreKind};

/// One store (a recording or a blueprint) as a list of messages.
pub(super) struct Store {
    id: StoreId,
    msgs: Vec<LogMsg>,
}

impl Store {
    /// A new store with a random id; its first message announces it.
    pub fn new(kind: StoreKind, app_id: &'static str) -> Self {
        let id = StoreId::random(kind, app_id);
        let info = StoreInfo::new(id.clone(), StoreSource::Other("cpsbench".into()));
        Store {
            msgs: vec![LogMsg::SetStoreInfo(SetStoreInfo {
                row_id: *RowId::new(),
                info,
            })],
            id,
        }
    }

    fn push(&mut self, chunk: Chunk) -> anyhow::Result<()> {
        self.msgs
            .push(LogMsg::ArrowMsg(self.id.clone(), chunk.to_arrow_msg()?));
        Ok(())
    }

    /// One chunk with one row per `(time, data)`; an empty time point is static.
    pub fn rows<'a>(
        &mut self,
        path: impl Into<EntityPath>,
        rows: impl IntoIterator<Item = (TimePoint, &'a dyn AsComponents)>,
    ) -> anyhow::Result<()> {
        let mut b = Chunk::builder(path.into());
        for (t, data) in rows {
            b = b.with_archetype(RowId::new(), t, data);
        }
        self.push(b.build()?)
    }

    /// One static row (never changes, holds on every timeline).
    pub fn log_static(
        &mut self,
        path: impl Into<EntityPath>,
        data: &dyn AsComponents,
    ) -> anyhow::Result<()> {
        self.rows(path, [(TimePoint::default(), data)])
    }

    /// A recording property (shown in the viewer's recording panel).
    pub fn property(&mut self, name: &str, data: &dyn AsComponents) -> anyhow::Result<()> {
        self.log_static(EntityPath::properties().join(&EntityPath::from(name)), data)
    }

    /// One chunk from columns: one row per time value.
    pub fn columns(
        &mut self,
        path: impl Into<EntityPath>,
        times: impl IntoIterator<Item = TimeColumn>,
        columns: impl IntoIterator<Item = SerializedComponentColumn>,
    ) -> anyhow::Result<()> {
        let timelines = times
            .into_iter()
            .map(|c| (*c.timeline().name(), c))
            .collect();
        let components: ChunkComponents = columns
            .into_iter()
            .map(|c| (c.descriptor, c.list_array))
            .collect();
        self.push(Chunk::from_auto_row_ids(
            ChunkId::new(),
            path.into(),
            timelines,
            components,
        )?)
    }

    /// The messages so far; for a blueprint, followed by the command that activates it.
    pub fn into_messages(mut self, activate: bool) -> Vec<LogMsg> {
        if activate {
            self.msgs.push(LogMsg::BlueprintActivationCommand(
                BlueprintActivationCommand {
                    blueprint_id: self.id.clone(),
                    make_active: true,
                    make_default: true,
                },
            ));
        }
        self.msgs
    }
}
