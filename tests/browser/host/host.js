// Renders Foxglove Studio's App with the data sources a viewer of krr-assistant needs (the
// Foxglove WebSocket and a remote MCAP file), an in-memory app configuration and an in-memory
// layout storage holding one layout, the one at ./layout.json (served by the test).
/* global React, ReactDOM */
"use strict";

const studio = window; // the UMD bundle put its exports on the window

class MemoryConfiguration {
  constructor() { this.values = new Map(); this.listeners = new Map(); }
  get(key) { return this.values.get(key); }
  async set(key, value) {
    this.values.set(key, value);
    for (const cb of this.listeners.get(key) ?? []) cb(value);
  }
  addChangeListener(key, cb) {
    if (!this.listeners.has(key)) this.listeners.set(key, new Set());
    this.listeners.get(key).add(cb);
  }
  removeChangeListener(key, cb) { this.listeners.get(key)?.delete(cb); }
}

class MemoryLayoutStorage {
  constructor(layouts) { this.byNamespace = new Map([["local", new Map()]]);
    for (const layout of layouts) this.byNamespace.get("local").set(layout.id, layout); }
  ns(namespace) {
    if (!this.byNamespace.has(namespace)) this.byNamespace.set(namespace, new Map());
    return this.byNamespace.get(namespace);
  }
  async list(namespace) { return [...this.ns(namespace).values()]; }
  async get(namespace, id) { return this.ns(namespace).get(id); }
  async put(namespace, layout) { this.ns(namespace).set(layout.id, layout); return layout; }
  async delete(namespace, id) { this.ns(namespace).delete(id); }
  async importLayouts() {}
}

async function main() {
  const data = await (await fetch("layout.json")).json();
  const now = new Date().toISOString();
  const layout = { id: "krr-assistant", name: "krr-assistant", permission: "CREATOR_WRITE",
    baseline: { data, savedAt: now }, working: undefined, syncInfo: undefined };
  // Studio opens the layout its user profile names (else it makes a "Default" one).
  localStorage.setItem("studio.profile-data", JSON.stringify({ currentLayoutId: layout.id }));
  await studio.waitForFonts();
  await studio.initI18n();
  const props = {
    deepLinks: [window.location.href],
    appConfiguration: new MemoryConfiguration(),
    dataSources: [new studio.FoxgloveWebSocketDataSourceFactory(),
                  new studio.RemoteDataSourceFactory()],
    layoutStorage: new MemoryLayoutStorage([layout]),
    extensionLoaders: [],
    enableLaunchPreferenceScreen: false,
    enableGlobalCss: true,
  };
  ReactDOM.render(React.createElement(studio.App, props), document.getElementById("root"));
}

main().catch((err) => {
  document.body.setAttribute("data-host-error", String(err));
  console.error("host page:", err);
});
