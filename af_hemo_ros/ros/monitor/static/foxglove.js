// A minimal Foxglove WebSocket protocol client (subprotocol foxglove.sdk.v1, as foxglove-sdk
// 0.30 speaks it; foxglove.websocket.v1 offered too for older servers).
import { CdrReader, CdrWriter, parseDefinitions } from './cdr.js';

const SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1'];
const OP_MESSAGE_DATA = 1, OP_TIME = 2, OP_SERVICE_RESPONSE = 3;      // server -> client
const OP_SERVICE_REQUEST = 2;                                       // client -> server
const SERVICE_TIMEOUT_MS = 10000;

export class FoxgloveConnection {
  constructor(url, handlers = {}) {
    this.url = url;
    this.handlers = handlers;   // onOpen, onClose, onChannels, onServices, onStatus, onTime
    this.channels = new Map();  // id -> channel
    this.services = new Map();  // name -> service
    this.subscriptions = new Map();  // subscription id -> {reader, callback}
    this.calls = new Map();     // call id -> {resolve, reject, reader, timer}
    this.nextId = 1;
    this.connect();
  }

  connect() {
    this.ws = new WebSocket(this.url, SUBPROTOCOLS);
    this.ws.binaryType = 'arraybuffer';
    this.ws.onopen = () => this.handlers.onOpen?.();
    this.ws.onclose = () => {
      this.channels.clear(); this.services.clear(); this.subscriptions.clear();
      for (const call of this.calls.values()) call.reject(new Error('connection lost'));
      this.calls.clear();
      this.handlers.onClose?.();
      setTimeout(() => this.connect(), 2000);       // the server may come later: keep trying
    };
    this.ws.onmessage = (event) => {
      if (typeof event.data === 'string') this.onJson(JSON.parse(event.data));
      else this.onBinary(new Uint8Array(event.data));
    };
  }

  onJson(msg) {
    switch (msg.op) {
      case 'advertise':
        for (const ch of msg.channels) this.channels.set(ch.id, ch);
        this.handlers.onChannels?.(); break;
      case 'unadvertise':
        for (const id of msg.channelIds) this.channels.delete(id);
        for (const [subId, sub] of this.subscriptions) if (msg.channelIds.includes(sub.channelId)) this.subscriptions.delete(subId);
        this.handlers.onChannels?.(); break;
      case 'advertiseServices':
        for (const s of msg.services) this.services.set(s.name, s);
        this.handlers.onServices?.(); break;
      case 'unadvertiseServices':
        for (const [name, s] of this.services) if (msg.serviceIds.includes(s.id)) this.services.delete(name);
        this.handlers.onServices?.(); break;
      case 'status':
        this.handlers.onStatus?.(msg); break;
      case 'serviceCallFailure': {
        const call = this.calls.get(msg.callId);
        if (call) { this.calls.delete(msg.callId); clearTimeout(call.timer); call.reject(new Error(msg.message)); }
        break;
      }
      default: break;
    }
  }

  onBinary(bytes) {
    const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    const op = bytes[0];
    if (op === OP_MESSAGE_DATA) {
      const sub = this.subscriptions.get(view.getUint32(1, true));
      if (!sub) return;
      const logTimeNs = view.getBigUint64(5, true);
      sub.callback(sub.reader.read(bytes.subarray(13)), logTimeNs);
    } else if (op === OP_TIME) {
      this.handlers.onTime?.(view.getBigUint64(1, true));
    } else if (op === OP_SERVICE_RESPONSE) {
      const callId = view.getUint32(5, true);
      const encodingLength = view.getUint32(9, true);
      const call = this.calls.get(callId);
      if (!call) return;
      this.calls.delete(callId);
      clearTimeout(call.timer);
      try { call.resolve(call.reader.read(bytes.subarray(13 + encodingLength))); }
      catch (err) { call.reject(err); }
    }
  }

  channelByTopic(topic) {
    for (const ch of this.channels.values()) if (ch.topic === topic) return ch;
    return null;
  }

  subscribe(topic, callback) {
    const ch = this.channelByTopic(topic);
    if (!ch || ch.encoding !== 'cdr') return null;
    const id = this.nextId++;
    this.subscriptions.set(id, { channelId: ch.id, reader: new CdrReader(parseDefinitions(ch.schemaName, ch.schema)), callback });
    this.send({ op: 'subscribe', subscriptions: [{ id, channelId: ch.id }] });
    return id;
  }

  isSubscribed(id) { return this.subscriptions.has(id); }

  unsubscribe(id) {
    if (!this.subscriptions.delete(id)) return;
    this.send({ op: 'unsubscribe', subscriptionIds: [id] });
  }

  callService(name, request) {
    const svc = this.services.get(name);
    if (!svc) return Promise.reject(new Error(`service ${name} is not available`));
    const writer = new CdrWriter(parseDefinitions(svc.request.schemaName, svc.request.schema));
    const reader = new CdrReader(parseDefinitions(svc.response.schemaName, svc.response.schema));
    const payload = writer.write(request);
    const encoding = new TextEncoder().encode('cdr');
    const frame = new Uint8Array(13 + encoding.length + payload.length);
    const view = new DataView(frame.buffer);
    const callId = this.nextId++;
    frame[0] = OP_SERVICE_REQUEST;
    view.setUint32(1, svc.id, true);
    view.setUint32(5, callId, true);
    view.setUint32(9, encoding.length, true);
    frame.set(encoding, 13);
    frame.set(payload, 13 + encoding.length);
    return new Promise((resolve, reject) => {
      const timer = setTimeout(() => {
        this.calls.delete(callId);
        reject(new Error(`${name}: no answer within ${SERVICE_TIMEOUT_MS / 1000} s`));
      }, SERVICE_TIMEOUT_MS);
      this.calls.set(callId, { resolve, reject, reader, timer });
      this.ws.send(frame);
    });
  }

  send(msg) {
    if (this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify(msg));
  }
}
