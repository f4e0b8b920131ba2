// The live session's WebSocket: JSON text messages both ways, binary .glb frames from the
// server, and reconnection with backoff when the connection drops. Reports through callbacks.
export class Connection {
  /**
   * @param {string} url  the server's websocket_url (GET /api/v1/config)
   * @param {object} on   {open(reconnected), close(info), text(msg), binary(ArrayBuffer)}
   */
  constructor(url, on) {
    this.url = url;
    this.on = on;
    this.socket = null;
    this.attempt = 0;
    this.everOpened = false;
    this.timer = null;
    this.awayMessage = null;
    this.connect();
  }

  get open() {
    return this.socket !== null && this.socket.readyState === WebSocket.OPEN;
  }

  connect() {
    clearTimeout(this.timer);
    const socket = new WebSocket(this.url);
    socket.binaryType = 'arraybuffer';
    this.socket = socket;
    socket.onopen = () => {
      const reconnected = this.everOpened;
      this.everOpened = true;
      this.attempt = 0;
      this.on.open(reconnected);
    };
    socket.onmessage = (e) => {
      if (typeof e.data === 'string') {
        let msg;
        try {
          msg = JSON.parse(e.data);
        } catch {
          return;
        }
        this.on.text(msg);
      } else {
        this.on.binary(e.data);
      }
    };
    socket.onclose = (e) => {
      if (this.socket !== socket) return;
      this.socket = null;
      // The server said it is going away (a drain): reconnect soon, with a little jitter so a
      // replica's sessions do not all land at once; behind a proxy they reach another replica.
      // Otherwise backoff 0.5 s, 1 s, 2 s, ... capped at 8 s.
      const goingAway = this.awayMessage;
      this.awayMessage = null;
      const delay = goingAway !== null && this.attempt === 0
        ? 200 + Math.floor(Math.random() * 300)
        : Math.min(8000, 500 * 2 ** this.attempt);
      this.attempt += 1;
      this.on.close({ code: e.code, reason: e.reason, delay, attempt: this.attempt, wasOpen: this.everOpened, goingAway });
      this.timer = setTimeout(() => this.connect(), delay);
    };
  }

  /** The server's going_away event: the close that follows is expected; reconnect soon. */
  goingAway(message) {
    this.awayMessage = message;
  }

  /** Sends a message object as JSON; false when the socket is not open. */
  send(msg) {
    if (!this.open) return false;
    this.socket.send(JSON.stringify(msg));
    return true;
  }

  /** Drops the connection as a network failure would (used by tests and the debug menu). */
  drop() {
    if (this.socket) this.socket.close(4000, 'dropped by the client');
  }
}
