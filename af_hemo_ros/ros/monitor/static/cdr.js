// ROS 2 message definitions (ros2msg, rosbag2's concatenated form) and a CDR codec for them.
// XCDR1 as ROS 2 writes it: 4-byte encapsulation header (00 01 = little endian), then each
// primitive aligned to its size relative to the end of that header; strings are uint32 length
// (with the terminating NUL) + bytes; sequences are uint32 count + elements.

const PRIMITIVES = {
  bool: [1, 'Uint8'], byte: [1, 'Uint8'], char: [1, 'Uint8'], int8: [1, 'Int8'], uint8: [1, 'Uint8'],
  int16: [2, 'Int16'], uint16: [2, 'Uint16'], int32: [4, 'Int32'], uint32: [4, 'Uint32'],
  int64: [8, 'BigInt64'], uint64: [8, 'BigUint64'], float32: [4, 'Float32'], float64: [8, 'Float64'],
};
const DELIMITER = /\n={80}\n/;

function shortName(name) {            // "pkg/msg/Type" -> "pkg/Type"
  const parts = name.split('/');
  return parts.length === 3 ? `${parts[0]}/${parts[2]}` : name;
}

function parseField(line, pkg) {
  const m = line.match(/^([A-Za-z0-9_/]+)(<=\d+)?(\[(<=)?(\d*)\])?\s+([A-Za-z_][A-Za-z0-9_]*)(\s+.*)?$/);
  if (!m) throw new Error(`cannot parse field "${line}"`);
  let type = m[1];
  if (type === 'wstring') throw new Error('wstring is not supported');
  const isArray = m[3] !== undefined;
  const fixedLength = isArray && !m[4] && m[5] !== '' ? Number(m[5]) : null;
  if (!(type in PRIMITIVES) && type !== 'string') {
    if (type === 'Header') type = 'std_msgs/Header';
    else if (!type.includes('/')) type = `${pkg}/${type}`;
    type = shortName(type);
  }
  return { name: m[6], type, isArray, fixedLength };
}

export function parseDefinitions(rootName, text) {
  const types = new Map();
  const sections = text.split(DELIMITER);
  sections.forEach((section, i) => {
    let lines = section.split('\n');
    let name = shortName(rootName);
    if (i > 0) {
      const header = lines[0].match(/^MSG: (\S+)/);
      if (!header) throw new Error(`section ${i} of ${rootName} has no "MSG:" line`);
      name = shortName(header[1]);
      lines = lines.slice(1);
    }
    const pkg = name.split('/')[0];
    const fields = [];
    for (const raw of lines) {
      const line = raw.replace(/#.*$/, '').trim();
      if (!line) continue;
      if (/^[A-Za-z0-9_/]+\s+[A-Z0-9_]+\s*=/.test(line)) continue;      // a constant
      fields.push(parseField(line, pkg));
    }
    types.set(name, fields);
  });
  return { root: shortName(rootName), types };
}

export class CdrReader {
  constructor(definitions) { this.defs = definitions; this.text = new TextDecoder(); }

  read(bytes) {
    this.view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    this.bytes = bytes;
    this.le = bytes[1] === 1;
    this.off = 4;
    return this.struct(this.defs.root);
  }

  align(n) { this.off += (n - ((this.off - 4) % n)) % n; }

  primitive(type) {
    const [size, kind] = PRIMITIVES[type];
    this.align(size);
    let v = this.view[`get${kind}`](this.off, this.le);
    this.off += size;
    if (typeof v === 'bigint') v = Number(v);
    return type === 'bool' ? v !== 0 : v;
  }

  string() {
    const n = this.primitive('uint32');
    const s = n > 0 ? this.text.decode(this.bytes.subarray(this.off, this.off + n - 1)) : '';
    this.off += n;
    return s;
  }

  value(type) {
    if (type in PRIMITIVES) return this.primitive(type);
    if (type === 'string') return this.string();
    return this.struct(type);
  }

  struct(type) {
    const fields = this.defs.types.get(type);
    if (!fields) throw new Error(`no definition for ${type}`);
    if (fields.length === 0) { this.off += 1; return {}; }          // rosidl's placeholder byte
    const out = {};
    for (const f of fields) {
      if (!f.isArray) { out[f.name] = this.value(f.type); continue; }
      const n = f.fixedLength ?? this.primitive('uint32');
      const arr = new Array(n);
      for (let i = 0; i < n; i++) arr[i] = this.value(f.type);
      out[f.name] = arr;
    }
    return out;
  }
}

export class CdrWriter {
  constructor(definitions) { this.defs = definitions; this.text = new TextEncoder(); }

  write(obj) {
    this.buf = new Uint8Array(64);
    this.off = 4;
    this.buf.set([0, 1, 0, 0]);
    this.struct(this.defs.root, obj ?? {});
    return this.buf.slice(0, this.off);
  }

  reserve(n) {
    if (this.off + n <= this.buf.length) return;
    const bigger = new Uint8Array(Math.max(this.buf.length * 2, this.off + n));
    bigger.set(this.buf);
    this.buf = bigger;
  }

  align(n) {
    const pad = (n - ((this.off - 4) % n)) % n;
    this.reserve(pad);
    this.off += pad;
  }

  primitive(type, v) {
    const [size, kind] = PRIMITIVES[type];
    this.align(size);
    this.reserve(size);
    const view = new DataView(this.buf.buffer);
    if (kind.startsWith('Big')) v = BigInt(Math.trunc(Number(v ?? 0)));
    else if (type === 'bool') v = v ? 1 : 0;
    else v = Number(v ?? 0);
    view[`set${kind}`](this.off, v, true);
    this.off += size;
  }

  string(s) {
    const b = this.text.encode(String(s ?? ''));
    this.primitive('uint32', b.length + 1);
    this.reserve(b.length + 1);
    this.buf.set(b, this.off);
    this.buf[this.off + b.length] = 0;
    this.off += b.length + 1;
  }

  value(type, v) {
    if (type in PRIMITIVES) this.primitive(type, v);
    else if (type === 'string') this.string(v);
    else this.struct(type, v ?? {});
  }

  struct(type, obj) {
    const fields = this.defs.types.get(type);
    if (!fields) throw new Error(`no definition for ${type}`);
    if (fields.length === 0) { this.primitive('uint8', 0); return; }
    for (const f of fields) {
      const v = obj[f.name];
      if (!f.isArray) { this.value(f.type, v); continue; }
      const arr = v ?? [];
      if (f.fixedLength === null) this.primitive('uint32', arr.length);
      const n = f.fixedLength ?? arr.length;
      for (let i = 0; i < n; i++) this.value(f.type, arr[i]);
    }
  }
}
